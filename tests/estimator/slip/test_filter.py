"""Slip: eq. 4, the paper's spline, and the Kalman filter on a synthetic slip ramp."""

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.slip.filter import SlipFilter, SlipFilterConfig, slip_eq4, spline_slip, step_delay_s
from estimator.slip.travel_estimate import TravelEstimate

DT, V = 0.05, 0.02
SIGMA_M = 0.003


def ramp(t, t0=3.0, t1=23.0):
    """True slip: 0 until t0, linear to 1 at t1, then 1."""
    return np.clip((t - t0) / (t1 - t0), 0.0, 1.0)


def run(seed, slip_fn, duration=26.0, sigma=SIGMA_M):
    """Per-line travel estimates (truth + noise) through the filter; returns t, true slip, estimates."""
    rng = np.random.default_rng(seed)
    f = SlipFilter()
    y = y_prev = 0.0
    t_all, s_true, out = [], [], []
    for i in range(int(duration / DT)):
        t = i * DT
        s = float(slip_fn(t))
        y += V * (1 - s) * DT
        ye = y + rng.normal(0, sigma)
        out.append(f.update(TravelEstimate(t, ye, ye - y_prev, sigma, True), V))
        y_prev = ye
        t_all.append(t)
        s_true.append(s)
    return np.array(t_all), np.array(s_true), out


def test_eq4_known_answer():
    d = np.array([1.0, 1.0, 0.5, 0.5, 0.0])
    s = slip_eq4(d, np.ones(5), 1)
    assert np.isnan(s[0])
    assert s[1:] == pytest.approx([0.0, 0.25, 0.5, 0.75])
    with pytest.raises(ConfigError):
        slip_eq4(d, np.ones(5), -1)


def test_spline_follows_ramp_late():
    rng = np.random.default_rng(0)
    t = np.arange(0, 26, DT)
    travel = np.cumsum(V * (1 - ramp(t)) * DT) + rng.normal(0, SIGMA_M, t.size)
    s = spline_slip(t, travel, V, knot_s=2.0)
    late = t > 8
    assert np.sqrt(np.mean((s[late] - ramp(t)[late]) ** 2)) < 0.1


def test_spline_needs_a_knot_interval_of_data():
    t = np.arange(0, 1.0, DT)
    assert np.isnan(spline_slip(t, V * t, V, knot_s=2.0)).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_filter_tracks_ramp(seed):
    t, s_true, est = run(seed, ramp)
    s = np.array([e.slip for e in est])
    sig = np.array([e.sigma for e in est])
    m = t >= 3.0
    assert np.sqrt(np.mean((s[m] - s_true[m]) ** 2)) <= 0.05
    assert np.mean(np.abs(s[m] - s_true[m]) < 3 * sig[m]) > 0.9
    assert all(e.valid for e in est)


def test_filter_no_slip_stays_low():
    t, _, est = run(5, lambda t: 0.0)
    s = np.array([e.slip for e in est])[t > 3]
    assert np.abs(s).max() < 0.25


def test_step_delay_is_stated_and_finite():
    delay = step_delay_s(sigma_m=SIGMA_M)
    assert 0.3 < delay < 2.5
    assert step_delay_s(SlipFilterConfig(jerk_noise=1e-3), sigma_m=SIGMA_M) < delay


def test_invalid_estimates_and_low_speed():
    f = SlipFilter()
    first = f.update(TravelEstimate.invalid(0.0, "x"), V)
    assert not first.valid and "no travel" in first.reason
    assert f.update(TravelEstimate(0.05, 0.0, 0.0, 0.003, True), V).valid
    stopped = f.update(TravelEstimate(0.10, 0.0, 0.0, 0.003, True), 0.0)
    assert not stopped.valid and "speed" in stopped.reason


def test_bad_config():
    with pytest.raises(ConfigError, match="jerk_noise"):
        SlipFilterConfig(jerk_noise=0.0)


def test_full_slip_is_clamped_with_honest_sigma():
    t, _, est = run(3, lambda t: 1.0 if t > 3 else 0.0)
    late = [e for e, ti in zip(est, t, strict=True) if ti > 8]
    assert all(0.0 <= e.slip <= 1.0 for e in est)
    assert max(e.slip_raw for e in late) > 1.0  # the unclamped state does overshoot
    for e in late:
        assert e.sigma >= abs(e.slip_raw - e.slip)


def test_outlier_is_gated_and_flagged():
    f = SlipFilter(SlipFilterConfig(gate_sigma=3.0))
    y = 0.0
    for i in range(100):
        y += V * DT
        f.update(TravelEstimate(i * DT, y, V * DT, SIGMA_M, True), V)
    before = f.update(TravelEstimate(100 * DT, y + V * DT, V * DT, SIGMA_M, True), V)
    jump = f.update(TravelEstimate(101 * DT, y + 0.2, 0.2 - V * DT, SIGMA_M, True), V)
    assert jump.rejected and "outlier" in jump.reason and jump.valid
    assert abs(jump.slip - before.slip) < 0.05
    assert f.rejected_total == 1
