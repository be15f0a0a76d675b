"""``np.interp`` at one time in plain floats, the same result to the last bit (numpy's own formula).

numpy converts its table to arrays on every call; a scalar query against a list of knots (the tilt
motor's, a slip profile's) pays that conversion many times per simulated second. This follows
numpy's compiled interp: the values at the ends outside the table, the knot's own value at a knot,
else ``slope * (x - xs[j]) + ys[j]`` with ``slope = (ys[j+1] - ys[j]) / (xs[j+1] - xs[j])``.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence


def interp_one(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    """``float(np.interp(x, xs, ys))`` for one finite or NaN ``x`` and a non-empty increasing ``xs``."""
    if x > xs[-1]:
        return float(ys[-1])
    if x < xs[0]:
        return float(ys[0])
    if x == xs[-1]:
        return float(ys[-1])
    if math.isnan(x):
        return math.nan
    j = bisect_right(xs, x) - 1
    if x == xs[j]:
        return float(ys[j])
    slope = (ys[j + 1] - ys[j]) / (xs[j + 1] - xs[j])
    value = slope * (x - xs[j]) + ys[j]
    if math.isnan(value):
        value = slope * (x - xs[j + 1]) + ys[j + 1]
        if math.isnan(value) and ys[j] == ys[j + 1]:
            value = ys[j]
    return float(value)
