"""The stuck-risk trend: weighted linear fit, its uncertainty, and the projected time to stuck."""

import math

import numpy as np
import pytest

from estimator.errors import ConfigError
from gse.models.trend import LevelClock, TrendConfig, fit_trend


def ramp(seed, slope=0.05, s_now=0.5, sigma=0.02, n=100, window=5.0):
    rng = np.random.default_rng(seed)
    t = np.linspace(10.0 - window, 10.0, n)
    s = s_now + slope * (t - 10.0) + rng.normal(0, sigma, n)
    return t, s, np.full(n, sigma)


def test_projection_on_a_known_ramp_is_within_its_stated_uncertainty():
    trend = fit_trend(*ramp(1), stuck_threshold=0.9)
    assert trend.rising
    assert trend.slope_per_s == pytest.approx(0.05, abs=4 * trend.slope_sigma_per_s)
    assert trend.time_to_stuck_s == pytest.approx(8.0, abs=3 * trend.time_to_stuck_sigma_s)
    assert 0.1 < trend.time_to_stuck_sigma_s < 3.0


def test_stated_uncertainty_covers_the_truth_about_68_percent_of_the_time():
    inside = 0
    for seed in range(300):
        trend = fit_trend(*ramp(seed), stuck_threshold=0.9)
        inside += abs(trend.time_to_stuck_s - 8.0) <= trend.time_to_stuck_sigma_s
    assert 0.58 < inside / 300 < 0.78


def test_flat_or_falling_slip_has_no_projection():
    for slope in (0.0, -0.05):
        trend = fit_trend(*ramp(2, slope=slope, s_now=0.4), stuck_threshold=0.9)
        assert trend is not None and not trend.rising and trend.time_to_stuck_s is None


def test_already_at_stuck_projects_zero():
    trend = fit_trend(*ramp(3, slope=0.0, s_now=0.95, sigma=0.01), stuck_threshold=0.9)
    assert trend.time_to_stuck_s == 0.0


def test_window_uses_only_recent_points_and_few_points_give_none():
    t, s, sig = ramp(4, n=200, window=20.0)
    s[t < 5.0] = 5.0                       # old junk outside the 5 s window
    trend = fit_trend(t, s, sig, 0.9, TrendConfig(window_s=5.0))
    assert trend.n_points < 60 and trend.slope_per_s == pytest.approx(0.05, abs=0.02)
    assert fit_trend(t[:3], s[:3], sig[:3], 0.9) is None
    nan_sigma = fit_trend(t, s, np.full_like(s, np.nan), 0.9)
    assert nan_sigma is not None and math.isfinite(nan_sigma.slope_sigma_per_s)


def test_underestimated_sigmas_inflate_the_uncertainty():
    t, s, _ = ramp(5, sigma=0.05)
    honest = fit_trend(t, s, np.full_like(s, 0.05), 0.9)
    liar = fit_trend(t, s, np.full_like(s, 0.005), 0.9)
    assert liar.slope_sigma_per_s == pytest.approx(honest.slope_sigma_per_s, rel=0.2)


def test_bad_config_and_inputs_are_refused():
    with pytest.raises(ConfigError, match=r"TrendConfig: window_s: 0 is out of range; allowed 0 < value"):
        TrendConfig(window_s=0)
    with pytest.raises(ConfigError, match=r"TrendConfig: min_points: 2 is out of range; allowed 3 <= value"):
        TrendConfig(min_points=2)
    with pytest.raises(ValueError, match="differ in shape"):
        fit_trend(np.zeros(5), np.zeros(4), np.zeros(5), 0.9)


def test_level_clock_counts_time_since_entered():
    clock = LevelClock()
    assert math.isnan(clock.since_s())
    clock.update(1.0, 0)
    clock.update(3.0, 2)
    clock.update(7.5, 2)
    assert (clock.level, clock.since_s()) == (2, 4.5)
