"""The GNM-style baseline (Shah et al., GNM 2023): configuration, modeling, processor."""
