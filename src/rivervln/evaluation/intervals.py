"""Confidence intervals of a success rate: the one home of the Wilson score interval the report and the
scripts print beside an SR."""

from __future__ import annotations

import math

from rivervln.errors import ConfigError

Z_95 = 1.96  # the standard normal's two-sided 95 % quantile


def wilson_interval(k: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval (Wilson, 1927) of ``k`` successes in ``n`` trials at ``z`` (1.96: 95 %),
    as (low, high) within [0, 1]; (nan, nan) for no trials. Unlike the normal approximation it stays
    inside [0, 1] and is not empty at 0 or n successes (0 of 20: 0.00-0.16)."""
    for name, value in (("k", k), ("n", n)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ConfigError(f"a Wilson interval's {name} is a whole number >= 0; got {value!r:.40}")
    if k > n:
        raise ConfigError(f"a Wilson interval needs k <= n successes of n trials; got k={k}, n={n}")
    if isinstance(z, bool) or not isinstance(z, (int, float)) or not math.isfinite(z) or z <= 0:
        raise ConfigError(f"a Wilson interval's z is a finite number > 0 (1.96 for 95 %); got {z!r:.40}")
    if n == 0:
        return (math.nan, math.nan)
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return (max(0.0, centre - half), min(1.0, centre + half))
