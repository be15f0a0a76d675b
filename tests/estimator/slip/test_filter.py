"""Slip: eq. 4, the paper's spline, and the project's filter (Kalman + GLR jump test), synthetic histories."""

import math

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.onboard.config import SlipOptions
from estimator.slip.alarms import AlarmConfig
from estimator.slip.filter import SlipFilter, SlipFilterConfig, step_delay_s
from estimator.slip.paper_slip import slip_eq4, spline_slip
from estimator.slip.travel import TravelConfig
from estimator.slip.travel_estimate import TravelEstimate
from scenarios.slip_research.histories import HISTORIES, STOPS, random_history, synthetic_run

DT, V = 0.05, 0.02
SIGMA_M = 0.003
BUDGET_SIGMA_M = 0.001
"""Per-line error of the error budget (docs/slip.md): about 1 mm/s of speed error within 1 s at 2 cm/s."""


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
        out.append(f.update(TravelEstimate(t, ye, ye - y_prev, sigma, True), V * DT))
        y_prev = ye
        t_all.append(t)
        s_true.append(s)
    return np.array(t_all), np.array(s_true), out


def feed(f, n, y0=0.0, t0=0.0, slip=0.0, dy=None):
    """n lines at V with the given slip and no noise; returns the last estimate and the position."""
    y, out = y0, None
    for i in range(n):
        y += V * DT * (1 - slip)
        out = f.update(TravelEstimate(t0 + i * DT, y, V * DT * (1 - slip), SIGMA_M, True), V * DT)
    return out, y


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


def test_spline_spans_a_gap_in_the_travel():
    """Lines without a travel estimate for longer than a knot spacing (a long drive past the mapped
    ground): FITPACK refused knots with no data between them and the whole run raised."""
    rng = np.random.default_rng(1)
    t = np.arange(0, 30, DT)
    travel = V * 0.7 * t + rng.normal(0, SIGMA_M, t.size)
    travel[(t > 9.0) & (t < 16.0)] = np.nan
    s = spline_slip(t, travel, V, knot_s=2.0)
    away = (t > 3) & ((t < 8) | (t > 17)) & (t < 27)
    assert np.abs(s[away] - 0.3).max() < 0.1
    full = spline_slip(t, V * 0.7 * t, V, knot_s=2.0)
    assert np.abs(full[2:-2] - 0.3).max() < 1e-6  # without a gap every knot stays


def test_one_set_of_defaults_is_the_shipping_set():
    assert TravelConfig().slip_filter == SlipFilterConfig() == SlipOptions().filter
    assert SlipOptions().alarm_max_sigma == TravelConfig().alarm_max_sigma


LATENCY_S = 2.0
"""What the onboard may need beyond the oracle within the budget: the alarm's hold (persist_s, 0.3 s), the
jump test's five lines of evidence and the alarms' filter's lag (its decaying rate); measured at most 1.5 s
(30 mm at 2 cm/s: slip_ramp_down's stuck alarm) over the oracle's delay on the 24 runs below, 1.05 s when
the alarms judged the reported filter."""


def test_the_library_histories_within_the_budget():
    """Within the budget's per-line error, judged in commanded travel: each history's median slip RMSE
    <= 0.05; outside the oscillation no false stuck alarm and at most one false warning in 24 runs
    (measured: one, slip_constant seed 3); every warning and stuck alarm within the oracle's delay plus
    LATENCY_S of travel.

    The criteria of the scenarios (1.3 x and 2 x the oracle's delay) are not met here: told the history
    and 1 mm errors, the CUSUM oracle alarms 2-36 mm after the truth passes, within the onboard's fixed
    latency (median 2.0 x for the warning; docs/results/slip.md).
    """
    runs = {name: [synthetic_run(points, BUDGET_SIGMA_M, seed, stops=STOPS.get(name, ()))
                   for seed in range(4)] for name, points in HISTORIES.items()}
    slack_m = LATENCY_S * V
    false_warnings = 0
    for name, ms in runs.items():
        if name == "slip_oscillation":  # its own (known-miss) test below
            continue
        assert np.median([m["slip_rmse"] for m in ms]) <= 0.05, name
        for m in ms:
            assert m["false_stuck"] == 0 and m["false_cautions"] == 0, (name, m)
            false_warnings += m["false_warnings"]
            for level in ("warning", "stuck"):
                assert m[f"{level}_delay_m"] <= m[f"oracle_{level}_delay_m"] + slack_m, (name, level, m)
    assert false_warnings <= 1, false_warnings


@pytest.mark.xfail(strict=True, reason=(
    "known miss: the slow oscillation is followed with a lag, and the noise factor (noise_scale), which "
    "cannot tell a lag from correlated errors at the 1 s scale, reads the lag as noise and slows the "
    "filter further; measured median slip RMSE 0.19 at 1 mm per-line error (0.08 without the factor, "
    "0.06 with the earlier slip-rate noise of 0.02)"))
def test_slow_oscillation_within_the_budget():
    """The slow oscillation (16 s period) within the budget's per-line error: median slip RMSE <= 0.05."""
    runs = [synthetic_run(HISTORIES["slip_oscillation"], BUDGET_SIGMA_M, seed) for seed in range(4)]
    assert np.median([m["slip_rmse"] for m in runs]) <= 0.05


def test_random_histories_of_the_family_are_followed():
    """Histories not in the library (random steps, ramps, holds) within the budget: slip RMSE <= 0.05."""
    rmse = [synthetic_run(random_history(np.random.default_rng(k)), BUDGET_SIGMA_M, k)["slip_rmse"]
            for k in range(6)]
    assert np.median(rmse) <= 0.05, rmse


def test_noise_sigma_is_honest_on_a_ramp():
    rng = np.random.default_rng(4)
    f, y, y_prev, hits, n = SlipFilter(), 0.0, 0.0, 0, 0
    for i in range(520):
        t = i * DT
        y += V * (1 - ramp(t)) * DT
        ye = y + rng.normal(0, SIGMA_M)
        e = f.update(TravelEstimate(t, ye, ye - y_prev, SIGMA_M, True), V * DT)
        y_prev = ye
        if t > 5 and 0.05 < ramp(t) < 0.95:
            n += 1
            hits += abs(e.slip - ramp(t)) <= 2 * e.sigma
    assert hits / n > 0.85


def test_step_is_found_by_the_jump_test():
    f = SlipFilter()
    feed(f, 100)
    assert f.jumps == 0
    e, _ = feed(f, 20, y0=100 * V * DT, t0=100 * DT, slip=0.8)
    assert f.jumps >= 1 and abs(e.slip - 0.8) < 0.1
    assert step_delay_s(sigma_m=SIGMA_M) < 1.0


def test_invalid_estimates_and_standing_wheels():
    f = SlipFilter()
    first = f.update(TravelEstimate.invalid(0.0, "x"), V * DT)
    assert not first.valid and "no travel" in first.reason
    assert f.update(TravelEstimate(0.05, 0.0, 0.0, 0.003, True), V * DT).valid
    stopped = f.update(TravelEstimate(0.10, 0.0, 0.0, 0.003, True), 0.0)
    assert not stopped.valid and "stand" in stopped.reason and math.isnan(stopped.slip)
    assert f.state is not None and f.state.standing


def test_no_alarm_without_slip_under_errors_correlated_over_a_second():
    """No slip, per-line errors of a stated 3 mm that are really the mean of 1 s of AR(1) errors (lag-1
    correlation 0.95, as the nodding LRF's strips give): the noise factor makes the slip's std honest, and
    no alarm rises; with the factor held at 1 the jump test reads the errors as slip (the check can fail)."""
    from estimator.slip.alarms import StuckAlarm

    def alarms(config, seed):
        rng = np.random.default_rng(seed)
        n, e = 1200, np.zeros(1200)
        for i in range(1, n):
            e[i] = 0.95 * e[i - 1] + rng.normal(0.0, 0.003 * math.sqrt(1 - 0.95**2))
        f, alarm, raised, prev = SlipFilter(config), StuckAlarm(), [], 0.0
        for i in range(n):
            y = i * V * DT + e[i]
            out = f.update(TravelEstimate(i * DT, y, y - prev, 0.003, True), V * DT)
            prev = y
            raised += alarm.update(i * DT, out.slip, out.sigma) if out.valid else []
        return raised, f.noise.factor

    for seed in range(3):
        raised, factor = alarms(None, seed)
        assert raised == [] and factor > 3.0, (seed, factor, raised[:2])
    assert any(alarms(SlipFilterConfig(noise_max=1.0), seed)[0] for seed in range(3))


def test_bad_config():
    with pytest.raises(ConfigError, match="noise_prior"):
        SlipFilterConfig(noise_prior=5.0, noise_max=2.0)
    with pytest.raises(ConfigError, match="slip_accel_noise"):
        SlipFilterConfig(slip_accel_noise=0.0)
    with pytest.raises(ConfigError, match="gate_max_rejects"):
        SlipFilterConfig(gate_max_rejects=2.5)


def test_full_slip_is_clamped_with_honest_sigma():
    f = SlipFilter()
    feed(f, 60)
    e, _ = feed(f, 100, y0=60 * V * DT, t0=60 * DT, slip=1.0)
    assert 0.0 <= e.slip <= 1.0 and e.slip > 0.9
    assert e.sigma >= abs(e.slip_raw - e.slip)


def test_outlier_is_gated_and_flagged():
    f = SlipFilter()
    before, y = feed(f, 100)
    jump = f.update(TravelEstimate(100 * DT, y + 0.2, 0.2, SIGMA_M, True), V * DT)
    assert jump.rejected and "outlier" in jump.reason and jump.valid
    assert abs(jump.slip - before.slip) < 0.05
    assert f.rejected_total == 1


def test_no_alarm_without_slip_under_heavy_tailed_travel_errors():
    """No slip, the bench's 8.8 mm per-line error plus 2 % outliers and three 30 mm lock changes of the
    matcher (10..40 lines each), 60 s: no alarm (a lock change must not be read as slip)."""
    from estimator.slip.alarms import StuckAlarm

    for seed in range(4):
        rng = np.random.default_rng(seed)
        n = 1200
        y = np.arange(n) * V * DT + rng.normal(0, 0.0088, n)
        out = rng.random(n) < 0.02
        y[out] += rng.choice([-1, 1], out.sum()) * rng.uniform(0.03, 0.1, out.sum())
        for _ in range(3):
            i = rng.integers(100, n - 40)
            y[i:i + rng.integers(10, 40)] += rng.choice([-1, 1]) * 0.03
        f, alarm, on, raised, prev = SlipFilter(), StuckAlarm(), False, [], 0.0
        for i in range(n):
            e = f.update(TravelEstimate(i * DT, y[i], y[i] - prev, 0.0088, True), V * DT)
            prev = y[i]
            on = on or (e.valid and e.sigma <= TravelConfig().alarm_max_sigma)
            raised += alarm.update(i * DT, e.slip, e.sigma) if on and e.valid else []
        assert raised == [], (seed, raised[:2])


def test_a_step_that_outruns_the_gate_is_slip_not_a_new_lock():
    """0 -> 0.8 at 3 cm/s while the lines are wide (30 mm, as during the LRF's nod), then sharp (2 mm)
    lines far behind the prediction: the gated run is a slip step (the slip follows within 0.3 s of
    the gate's verdict), not a new lock of the matcher that would keep the old slip."""
    v, f, t, y = 0.03, SlipFilter(), 0.0, 0.0
    def line(slip, sigma):
        nonlocal t, y
        y += v * DT * (1 - slip)
        t += DT
        return f.update(TravelEstimate(t, y, v * DT * (1 - slip), sigma, True), v * DT)
    for _ in range(200):
        line(0.0, 0.002)
    for _ in range(35):
        line(0.8, 0.03)
    outs = [line(0.8, 0.002) for _ in range(12)]
    assert f.relocks == 0 and f.jumps >= 1
    assert abs(outs[-1].slip - 0.8) < 0.1, [round(o.slip, 2) for o in outs]


def test_the_sigma_band_holds_the_truth_where_the_filter_lags():
    """Histories of the family (random steps, ramps, holds; seeds not looked at before), 3 mm white errors:
    the 2-sigma band holds the truth on the judged lines of at least 90 % of them on average, where the
    Kalman filter's own sigma (consistency window off) holds it on fewer; the slip is the same (the alarms
    without their evidence gates, which read the honest sigma, are the same too)."""
    own = SlipFilterConfig(consistency_window_s=0.0)
    ungated = AlarmConfig(caution_sigmas=0.0, warning_sigmas=0.0, stuck_sigmas=0.0)
    with_window, without = [], []
    for k in range(40, 46):
        points = random_history(np.random.default_rng(k))
        a = synthetic_run(points, SIGMA_M, k, alarm=ungated)
        b = synthetic_run(points, SIGMA_M, k, config=own, alarm=ungated)
        with_window.append(a.pop("slip_sigma_coverage"))
        without.append(b.pop("slip_sigma_coverage"))
        assert a == pytest.approx(b, nan_ok=True), k  # the window widens the sigma, not the slip
    assert np.mean(with_window) >= 0.9, with_window
    assert np.mean(with_window) > np.mean(without) + 0.05, (with_window, without)


def test_a_lagging_filter_says_so_in_its_sigma():
    """After a step 0 -> 0.6 with 6 mm white errors the filter overshoots or lags for seconds; from 1.5 s
    after the step the reported 2-sigma band holds the truth on most lines, the filter's own on few."""
    reported, own = [], []
    for seed in range(4):
        t, s_true, out = run(seed, lambda t: 0.6 * (t >= 8.0), duration=16.0, sigma=0.006)
        after = t >= 9.5
        err = np.abs(np.array([o.slip for o in out]) - s_true)[after]
        reported.append(np.mean(err <= 2 * np.array([o.sigma for o in out])[after]))
        own.append(np.mean(err <= 2 * np.array([o.filter_sigma for o in out])[after]))
    assert np.mean(reported) >= 0.9, reported
    assert np.mean(own) < 0.6, own


def _overshoot(tau_s: float) -> float:
    """The noise-free filter's highest slip over 0.6 on a ramp 0 -> 0.6 over 6 s that then holds (the rate
    learnt on the ramp carries it past the plateau)."""
    f = SlipFilter(SlipFilterConfig(slip_rate_tau_s=tau_s))
    feed(f, 100)
    top, y = 0.0, V * DT * 100
    for i in range(600):
        t = (100 + i) * DT
        s = min(0.6, 0.1 * i * DT)
        y += V * DT * (1 - s)
        top = max(top, f.update(TravelEstimate(t, y, V * DT * (1 - s), SIGMA_M, True), V * DT).slip)
    return top - 0.6


def test_a_damped_slip_rate_carries_the_slip_less_far_past_a_ramp_s_end():
    """slip_rate_tau_s: the rate decays between lines (an Ornstein-Uhlenbeck rate), so the overshoot after a
    ramp ends is smaller than with the random-walk rate (0, the default)."""
    assert _overshoot(6.0) < _overshoot(0.0)
    assert SlipFilterConfig().slip_rate_tau_s == 0.0
    with pytest.raises(ConfigError, match="slip_rate_tau_s"):
        SlipFilterConfig(slip_rate_tau_s=-1.0)
