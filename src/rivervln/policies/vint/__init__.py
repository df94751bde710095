"""The ViNT-style baseline (Shah et al., ViNT 2023): configuration, modeling, processor."""
