"""The slip filter's jump tests: a GLR (Willsky and Jones) for a jump of one state component at a recent
line, and the slip-or-lock test for a run of gated lines.

The filter (estimator.slip.filter) runs one GLR detector for a slip jump and one for a position jump (the
matcher taking a new lock), and applies the likelier when it passes its threshold. Lines that its gate
rejects reach neither; when the gate has rejected several in a row, ``slip_or_lock`` decides from the
recent lines whether a slip step outran the gate or the matcher holds a new lock.
"""

from __future__ import annotations

import math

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


def slip_or_lock(dc: np.ndarray, z: np.ndarray, w: np.ndarray, p0: float,
                 s0: float) -> tuple[str, float, float] | None:
    """A run of gated lines: a slip step or a new lock of the matcher? The likelier, with its size.

    The recent lines (``dc`` commanded travel per line, ``z`` measured positions, NaN where none, ``w``
    their weights 1/sigma^2) are anchored at the first, with the filter's position ``p0`` and slip ``s0``
    after it. A slip step at line k leaves the positions behind the anchor's prediction by a ramp that
    grows with the commanded travel since k; a new lock of the matcher shifts them by a constant from
    k on. Each is fitted (one size, by weighted least squares) at every onset with at least
    MIN_EVIDENCE_LINES measured lines after it; the one that removes more of the weighted squared
    residual wins. Returns ("slip" or "lock", size, its variance), or None with too few lines.
    """
    c = np.cumsum(dc) - dc[0]
    r = z - (p0 + (1.0 - s0) * c)
    ok = np.isfinite(r) & (w > 0)
    ok[0] = False
    wr, w = np.where(ok, w * r, 0.0), np.where(ok, w, 0.0)
    idx = np.arange(len(c))
    after = idx[None, :] > idx[:, None]  # row: onset k, column: line i
    enough = (after & ok[None, :]).sum(axis=1) >= MIN_EVIDENCE_LINES
    if not enough.any():
        return None
    best = []
    for basis in (np.maximum(c[None, :] - c[:, None], 0.0), after.astype(float)):
        a, b = basis @ wr, (basis * basis) @ w
        gain = np.where(enough & (b > 0), a * a / np.where(b > 0, b, 1.0), -1.0)
        k = int(np.argmax(gain))
        size, var = (float(a[k] / b[k]), float(1.0 / b[k])) if b[k] > 0 else (0.0, math.inf)
        best.append((float(gain[k]), size, var))
    (g_slip, a_slip, v_slip), (g_lock, a_lock, v_lock) = best
    if g_slip > g_lock:
        return "slip", -a_slip, v_slip
    return "lock", a_lock, v_lock
