"""Statistics shared by the experiment verbs (success rates and means with 95 % intervals)."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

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


def mean_interval(values) -> tuple[float, float, float]:
    """Mean and its 95 % Student-t interval (mean, low, high); NaN for an empty list, NaN bounds for one value."""
    v = np.asarray(values, float)
    if len(v) == 0:
        return math.nan, math.nan, math.nan
    if len(v) == 1:
        return float(v[0]), math.nan, math.nan
    half = float(stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v)))
    return float(v.mean()), float(v.mean() - half), float(v.mean() + half)
