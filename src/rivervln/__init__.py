"""RiverVLN: a long-horizon vision-language navigation benchmark for unmanned surface vehicles on rivers,
and the PGT-NAV policy. The layers and their contracts: docs/architecture.md."""
