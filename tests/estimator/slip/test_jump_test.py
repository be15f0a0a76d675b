"""The slip-or-lock test on a run of gated lines: a slip step against a new lock of the matcher."""

import numpy as np

from estimator.slip.jump_test import MIN_EVIDENCE_LINES, slip_or_lock

DC = 0.0015
"""Commanded travel per line (3 cm/s at 20 Hz)."""


def lines(slip: np.ndarray, jump_m: np.ndarray, seed: int, sigma: float = 0.001):
    """Positions of lines with the given slip and lock offset per line, white errors of sigma."""
    rng = np.random.default_rng(seed)
    dc = np.full(slip.size, DC)
    p = np.cumsum(dc * (1 - slip)) - dc[0] * (1 - slip[0])
    return dc, p + jump_m + rng.normal(0, sigma, slip.size), np.full(slip.size, sigma**-2)


def test_a_slip_step_is_told_from_a_new_lock():
    n = np.arange(60)
    for seed in range(5):
        dc, z, w = lines(np.where(n >= 30, 0.8, 0.0), np.zeros(60), seed)
        kind, size, var = slip_or_lock(dc, z, w, 0.0, 0.0)
        assert kind == "slip" and abs(size - 0.8) < 3 * np.sqrt(var) + 0.02, (seed, kind, size, var)
        dc, z, w = lines(np.zeros(60), np.where(n >= 50, 0.03, 0.0), seed)
        kind, size, _ = slip_or_lock(dc, z, w, 0.0, 0.0)
        assert kind == "lock" and abs(size - 0.03) < 0.002, (seed, kind, size)


def test_the_anchor_slip_is_the_baseline():
    """A constant slip of 0.4 known at the anchor, then 0.9: the step found is +0.5, not +0.9."""
    n = np.arange(60)
    dc, z, w = lines(np.where(n >= 20, 0.9, 0.4), np.zeros(60), 0)
    kind, size, _ = slip_or_lock(dc, z, w, 0.0, 0.4)
    assert kind == "slip" and abs(size - 0.5) < 0.05


def test_too_few_measured_lines_give_no_verdict():
    dc, z, w = lines(np.zeros(MIN_EVIDENCE_LINES + 1), np.zeros(MIN_EVIDENCE_LINES + 1), 0)
    z[2:] = np.nan
    assert slip_or_lock(dc, z, w, 0.0, 0.0) is None
