"""PGT-NAV (paper §III-C) and its ablations: configuration, modeling, processor."""
