"""The slip filter's jump test: a GLR (Willsky and Jones) for a jump of one state component at a recent line.

The filter (estimator.slip.filter) runs one detector for a slip jump and one for a position jump (the
matcher taking a new lock), and applies the likelier when it passes its threshold.
"""

from __future__ import annotations

import numpy as np

MIN_EVIDENCE_LINES = 5
"""A jump is declared only from an onset at least this many lines old (one line is an outlier)."""


class JumpDetector:
    """GLR test for a jump of one state component at one of the last n lines, from the filter's innovations.

    For every candidate onset it carries the filter's error that a unit jump there would have caused
    (propagated through each line's transition and gain) and the sums that give the jump's least-squares
    size and its log-likelihood ratio. ``unit`` is the jump's direction in the state: the slip, or the
    position (the matcher taking a new lock, which must not be read as slip).
    """

    def __init__(self, n: int, unit: tuple[float, float, float]) -> None:
        self.n = n
        self.unit = unit
        self.clear()

    def clear(self) -> None:
        """Forget every candidate (after a jump is applied or a reset)."""
        self.err = np.zeros((0, 3))
        self.a = np.zeros(0)
        self.b = np.zeros(0)

    def step(self, f: np.ndarray, gain: np.ndarray, nu: float, s: float) -> None:
        """One line: a new candidate at this line, every candidate's signature and sums updated."""
        self.err = np.vstack([self.err, self.unit])[-self.n:] @ f.T
        self.a = np.r_[self.a, 0.0][-self.n:]
        self.b = np.r_[self.b, 0.0][-self.n:]
        g = self.err[:, 0]
        self.a = self.a + g * nu / s
        self.b = self.b + g * g / s
        self.err = self.err - np.outer(self.err[:, 0], gain)

    def best(self) -> tuple[float, float, np.ndarray, float] | None:
        """(log-likelihood ratio, jump size, error per unit jump, size variance) of the likeliest onset."""
        ok = self.b > 0
        ok[len(ok) - MIN_EVIDENCE_LINES + 1:] = False  # a jump needs a few lines of evidence, not one outlier
        if not ok.any():
            return None
        lam = np.where(ok, self.a**2 / np.where(ok, self.b, 1.0), 0.0)
        i = int(np.argmax(lam))
        return float(lam[i]), float(self.a[i] / self.b[i]), self.err[i].copy(), float(1.0 / self.b[i])
