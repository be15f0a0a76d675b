"""How much larger the per-line travel errors are, at the slip's time scale, than the matcher's sigma says.

The slip is a slope: what matters is the error of the position averaged over a second or two, not of one
line. On the bench the per-line errors are correlated over 1-2 s (the nodding LRF sees one ground strip
for a while, and the reference map's error there becomes a bias), so the mean of m lines has up to
several times the variance that m white errors of the matcher's sigma would give. And the matcher's
sigma is mis-scaled in a way that depends on its size: a line that fits sharply (sigma 1-3 mm) is often
off by 2 to 3 times that, a line with a wide sigma (above 8 mm) is usually better than it says.

``SigmaFloor`` measures the floor under the matcher's sigma: the error std f that each line has beside
what its sigma says, sigma_eff^2 = sigma^2 + f^2. Over the last ``window`` lines, f is the smallest value
for which the median of innovation^2 / (its predicted variance with sigma_eff), over the lines whose
sigma is below ``SHARP_FACTOR`` times the prior floor (the sharp fits), is the median of a chi-square
with one degree of freedom (0.455): 0 when the sharp fits are honest.

``NoiseScale`` measures that factor online from the filter's innovations: each innovation divided by
its line's sigma is summed in blocks of ``block_lines`` consecutive lines; the factor is the median of
(block sum)^2 / m over the last ``blocks`` blocks, divided by the median of a chi-square with one degree
of freedom (0.455), which it is for white errors of the stated sigma. The median ignores the few blocks
in which a true slip change has not yet been followed. Until ``min_blocks`` blocks are in, the prior
factor holds; the factor never falls below 1 (a cautious matcher stays trusted as cautious) nor rises
above ``max_factor``. The filter sums the innovations over sigma_eff.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

SHARP_FACTOR = 2.0
"""A sharp fit: a line whose sigma is below this many times the prior floor (the floor is fitted on them)."""
CHI2_1_MEDIAN = 0.454936
"""Median of a chi-square variable with one degree of freedom."""


class NoiseScale:
    """Online variance factor of the per-line errors over blocks of lines (see the module docstring)."""

    def __init__(self, block_lines: int, blocks: int, prior: float, max_factor: float,
                 min_blocks: int | None = None) -> None:
        if block_lines < 1 or blocks < 1 or not 1.0 <= prior <= max_factor:
            raise ValueError(f"NoiseScale(block_lines={block_lines}, blocks={blocks}, prior={prior}, "
                             f"max_factor={max_factor}): need block_lines, blocks >= 1 and "
                             "1 <= prior <= max_factor")
        self.block_lines, self.prior, self.max_factor = block_lines, prior, max_factor
        self.min_blocks = blocks // 2 if min_blocks is None else min_blocks
        self._ratios: deque[float] = deque(maxlen=blocks)
        self._sum, self._n = 0.0, 0
        self.factor = prior

    def add(self, u: float) -> None:
        """One line's innovation divided by its sigma (a non-finite value is skipped)."""
        if not math.isfinite(u):
            return
        self._sum += u
        self._n += 1
        if self._n >= self.block_lines:
            self.close_block()

    def close_block(self) -> None:
        """End the block being summed: kept when it holds at least half a block of lines, else dropped."""
        if 2 * self._n >= self.block_lines:
            self._ratios.append(self._sum * self._sum / self._n)
            if len(self._ratios) >= max(self.min_blocks, 1):
                est = float(np.median(self._ratios)) / CHI2_1_MEDIAN
                self.factor = min(max(est, 1.0), self.max_factor)
        self._sum, self._n = 0.0, 0


class SigmaFloor:
    """Online floor under the matcher's per-line sigma (see the module docstring): ``prior_m`` until
    ``min_lines`` of the last ``window`` lines are sharp fits (sigma below SHARP_FACTOR x the prior),
    then re-fitted on them every ``every`` lines, within [0, max_m]."""

    def __init__(self, window: int, every: int, prior_m: float, max_m: float, min_lines: int) -> None:
        if window < 2 or every < 1 or not 0 <= prior_m <= max_m or min_lines < 1:
            raise ValueError(f"SigmaFloor(window={window}, every={every}, prior_m={prior_m}, max_m={max_m}, "
                             f"min_lines={min_lines}): need window >= 2, every, min_lines >= 1 and "
                             "0 <= prior_m <= max_m")
        self.every, self.prior_m, self.max_m, self.min_lines = every, prior_m, max_m, min_lines
        self._nu2: deque[float] = deque(maxlen=window)
        self._pred: deque[float] = deque(maxlen=window)
        self._since = 0
        self.floor_m = prior_m

    def add(self, nu: float, pred_var: float, sigma_m: float) -> None:
        """One line: its innovation, the variance predicted without a floor, its sigma."""
        if not (math.isfinite(nu) and math.isfinite(pred_var) and math.isfinite(sigma_m)):
            return
        self._since += 1
        if sigma_m < SHARP_FACTOR * self.prior_m:
            self._nu2.append(nu * nu)
            self._pred.append(pred_var)
        if self._since >= self.every and len(self._nu2) >= self.min_lines:
            self._since = 0
            self.floor_m = self._fit()

    def _fit(self) -> float:
        """The smallest floor that makes the sharp fits' median normalised innovation^2 that of chi2(1)."""
        nu2, pred = np.asarray(self._nu2), np.asarray(self._pred)

        def excess(f: float) -> float:
            return float(np.median(nu2 / (pred + f * f))) - CHI2_1_MEDIAN

        if excess(0.0) <= 0.0:
            return 0.0
        if excess(self.max_m) >= 0.0:
            return self.max_m
        lo, hi = 0.0, self.max_m
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if excess(mid) > 0.0 else (lo, mid)
        return hi
