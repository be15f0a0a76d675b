"""The slip filter's model-error check: a windowed least-squares slip, and the sigma it widens."""

import math

import numpy as np
import pytest

from estimator.slip.consistency import MIN_LINES, WindowSlip, honest_sigma

DT, V = 0.05, 0.02


def window_fit(seed: int, slip: float, sigma_m: float, lines: int = 40) -> tuple[float, float]:
    """The window's fit over ``lines`` lines at 2 cm/s with white position errors of sigma_m."""
    rng = np.random.default_rng(seed)
    w = WindowSlip(lines)
    y = 0.0
    for _ in range(lines):
        y += (1.0 - slip) * V * DT
        w.add(V * DT, y + rng.normal(0.0, sigma_m), 1.0 / sigma_m**2)
    fit = w.fit()
    assert fit is not None
    return fit


def test_the_window_finds_the_slip_with_an_honest_spread():
    fits = np.array([window_fit(seed, 0.3, 0.003) for seed in range(300)])
    assert abs(fits[:, 0].mean() - 0.3) < 0.01
    spread, stated = fits[:, 0].std(), np.median(fits[:, 1])
    assert 0.8 < stated / spread < 1.3, (stated, spread)


def test_the_window_scale_follows_the_scatter_when_the_weights_understate_it():
    rng = np.random.default_rng(7)
    w = WindowSlip(40)
    y = 0.0
    for _ in range(40):
        y += V * DT
        w.add(V * DT, y + rng.normal(0.0, 0.01), 1.0 / 0.001**2)  # stated 1 mm, scattered 10 mm
    assert w.fit()[1] > 5 * window_fit(7, 0.0, 0.001)[1]


def test_no_fit_without_enough_lines_or_commanded_travel():
    w = WindowSlip(40)
    for i in range(MIN_LINES - 1):
        w.add(V * DT, i * V * DT, 1e6)
    assert w.fit() is None
    w.add(math.nan, 0.0, 1e6)  # no commanded travel: not a line, and the travel count stays finite
    w.add(V * DT, math.nan, 1e6)  # no position: not a line of the fit
    assert w.fit() is None
    w.add(V * DT, MIN_LINES * V * DT, 1e6)
    fit = w.fit()
    assert fit is not None and abs(fit[0]) < 1e-6
    standing = WindowSlip(20)
    for _ in range(20):
        standing.add(0.0, 0.5, 1e6)
    assert standing.fit() is None
    w.clear()
    assert w.fit() is None


def test_a_window_shorter_than_a_fit_needs_is_refused():
    with pytest.raises(ValueError, match="at least"):
        WindowSlip(MIN_LINES - 1)


def test_the_sigma_widens_by_the_disagreement_and_no_further_than_the_cap():
    assert honest_sigma(0.2, 0.05, None, 0.5) == 0.05
    assert honest_sigma(0.2, 0.05, (0.2, 0.1), 0.5) == pytest.approx(0.05)
    assert honest_sigma(0.2, 0.05, (0.5, 0.1), 0.5) == pytest.approx(math.hypot(0.05, 0.3))
    assert honest_sigma(0.0, 0.05, (-0.4, 0.1), 0.5) == pytest.approx(0.05)  # the window is clamped too
    assert honest_sigma(0.0, 0.05, (3.0, 0.1), 0.5) == pytest.approx(0.5)
    assert honest_sigma(0.0, 0.7, (1.0, 0.1), 0.5) == pytest.approx(0.7)  # never below the filter's own
