"""The slip filter's model error, read from its own lines: a windowed slope against the filter's slip.

The Kalman filter's covariance says how well it knows the slip if the slip moves as its model says (slow
changes, and jumps once the jump test has found them). Between a change of the truth and the filter's
following it (a step the test has not yet accepted, an oscillation faster than the slip-rate noise), the
filter is confident and wrong: on the bench's recorded drives its 2-sigma band held the truth on 40 % of
the judged lines of the slow oscillation and 59 % of the steps' (docs/results/slip.md, "Honest uncertainty").

``WindowSlip`` fits the slip over the last ``window`` lines by weighted least squares of the measured
position on the commanded travel (the position falls behind the command by the slip):
y = a + (1 - s) c. That estimate is noisy but follows any change within its window. Its difference from
the filter's slip, squared, is added to the filter's variance: where the two agree (constant slip, slow
ramps) the band barely widens; where the filter lags, it widens by about the lag. The window's own noise
is not subtracted, because the window lags a change too and so under-reads the filter's lag by about as
much (measured: docs/results/slip.md). The fit's scale is the lines' scatter about it when that is
larger than their weights say.
"""

from __future__ import annotations

import math
from collections import deque

MIN_LINES = 10
"""A window fit needs at least this many lines with a position."""


class WindowSlip:
    """Weighted least-squares slip over the last ``window`` lines (commanded travel, position, weight)."""

    def __init__(self, window: int) -> None:
        if window < MIN_LINES:
            raise ValueError(f"WindowSlip(window={window}): need at least {MIN_LINES} lines")
        self._lines: deque[tuple[float, float, float]] = deque(maxlen=window)
        self._c = 0.0

    def clear(self) -> None:
        """Forget the window (a new lock, a jump applied, a restart after a stand)."""
        self._lines.clear()

    def add(self, dc_m: float, z_m: float, weight: float) -> None:
        """One line: the commanded travel since the last, its measured position (NaN: none), 1 / sigma^2.
        A line without a finite commanded travel is left out and does not move the travel count."""
        if not math.isfinite(dc_m):
            return
        self._c += dc_m
        if math.isfinite(z_m) and weight > 0:
            self._lines.append((self._c, z_m, weight))

    def fit(self) -> tuple[float, float] | None:
        """(slip, its std) over the window, or None with too few lines or no commanded travel in it."""
        n = len(self._lines)
        if n < MIN_LINES:
            return None
        sw = sum(w for _, _, w in self._lines)
        cm = sum(w * c for c, _, w in self._lines) / sw
        zm = sum(w * z for _, z, w in self._lines) / sw
        sxx = sum(w * (c - cm) ** 2 for c, _, w in self._lines)
        if not sxx > 0:
            return None
        b = sum(w * (c - cm) * (z - zm) for c, z, w in self._lines) / sxx
        chi2 = sum(w * (z - zm - b * (c - cm)) ** 2 for c, z, w in self._lines) / (n - 2)
        return 1.0 - b, math.sqrt(max(chi2, 1.0) / sxx)


def honest_sigma(slip: float, sigma: float, window: tuple[float, float] | None, cap: float) -> float:
    """The filter's sigma widened by its disagreement with the window's slip (clamped to [0, 1]), at most
    ``cap`` (or the filter's own sigma when that is larger)."""
    if window is None or not math.isfinite(slip) or not math.isfinite(window[0]):
        return sigma
    gap = slip - min(max(window[0], 0.0), 1.0)
    return min(math.hypot(sigma, gap), max(sigma, cap))
