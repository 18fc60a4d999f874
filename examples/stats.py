"""Statistics shared by the experiment verbs (success rates with intervals)."""

from __future__ import annotations

import math

Z_95 = 1.959964
"""Standard-normal quantile of a two-sided 95 % interval."""


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion successes / n (fractions in [0, 1]; n = 0: [0, 1])."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)
