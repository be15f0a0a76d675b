"""A restart from a stand: the slip and its rate hold while the wheels stand, no trend or rise carried on."""

import numpy as np
import pytest

from estimator.slip.alarms import Level, StuckAlarm
from estimator.slip.filter import SlipFilter
from estimator.slip.travel import SlipWatch, TravelConfig
from estimator.slip.travel_estimate import TravelEstimate

DT, V = 0.05, 0.02
SIGMA_M = 0.001
"""The error budget's per-line error (docs/slip.md)."""
STAND_S = (12.0, 15.0)
RAMP_START_S, RAMP_RATE, SLIP_AFTER = 5.0, 0.1, 0.7
"""The true slip rises at 0.1 /s from 5 s and reaches 0.7 as the wheels stop: the filter carries a rate."""


def restart_drive(seed: int) -> np.ndarray:
    """Rows (t, true slip, filtered slip, filter's own sigma) of a ramp, a 3 s stand and a restart at 0.7."""
    rng = np.random.default_rng(seed)
    f = SlipFilter()
    y = y_prev = 0.0
    rows = []
    for i in range(int(20.0 / DT)):
        t = i * DT
        s = min(max((t - RAMP_START_S) * RAMP_RATE, 0.0), SLIP_AFTER)
        dc = 0.0 if STAND_S[0] <= t < STAND_S[1] else V * DT
        y += (1 - s) * dc
        ye = y + rng.normal(0.0, SIGMA_M)
        est = f.update(TravelEstimate(t, ye, ye - y_prev, SIGMA_M, True), dc)
        y_prev = ye
        rows.append((t, s, est.slip, est.filter_sigma))
    return np.array(rows)


def test_no_trend_carried_through_a_stand():
    """In the 2 s after the restart the confident slip is within 0.04 of the truth on average, per seed.

    Measured on seeds 0-7: -0.025..+0.023 (mean -0.001); with the rate carried through the stand (and
    the slip drifting by rate x stand while the wheels stood) +0.051..+0.089 on every seed (mean +0.069):
    the false stuck alarm of slip_stop_go at the datasheet sensor (docs/results/slip.md).
    """
    means = []
    for seed in range(8):
        rows = restart_drive(seed)
        after = (rows[:, 0] >= STAND_S[1]) & (rows[:, 0] < STAND_S[1] + 2.0) & (rows[:, 3] <= 0.15)
        assert after.sum() >= 30, seed
        means.append(float(np.mean(rows[after, 2] - rows[after, 1])))
    assert max(abs(m) for m in means) <= 0.04, means
    assert abs(float(np.mean(means))) <= 0.02, means


def test_slip_and_rate_hold_while_the_wheels_stand_and_the_rate_restarts_at_zero():
    """Standing lines without an estimate leave the slip and its rate as they were; the restart after a
    long stand keeps the slip (within [0, 1]) with the prior's std and starts the rate from 0."""
    f = SlipFilter()
    y = 0.0
    t = 0.0
    for i in range(200):  # a ramp: the rate is positive when the wheels stop
        t = i * DT
        s = min(0.05 * t, 0.9)
        y += (1 - s) * V * DT
        f.update(TravelEstimate(t, y, (1 - s) * V * DT, SIGMA_M, True), V * DT)
    assert f.state is not None
    _, s0, r0 = f.state.mean
    assert r0 > 0.02
    for i in range(1, 61):  # a 3 s stand, no estimate on any line
        f.update(TravelEstimate.invalid(t + i * DT, "no estimate"), 0.0)
    _, s1, r1 = f.state.mean
    assert (s1, r1) == (s0, r0)
    f.update(TravelEstimate.invalid(t + 61 * DT, "no estimate"), V * DT)
    _, s2, r2 = f.state.mean
    assert r2 == 0.0 and s2 == min(max(s0, 0.0), 1.0)
    # the prior's std, plus one line's process noise
    assert f.state.covariance[1][1] ** 0.5 == pytest.approx(f.config.prior_sigma, rel=1e-4)


def test_a_rise_begun_before_a_stand_does_not_complete_on_the_first_estimate_after_it():
    """The stuck count starts just before the wheels stop; the first slip after the stand (its std the
    prior's) does not raise it, and a slip that then holds for persist_s again does."""
    alarm = StuckAlarm()
    assert alarm.update(0.0, 0.95, 0.05) == [] and alarm.update(0.05, 0.95, 0.05) == []
    alarm.undefined()  # the wheels stand: no slip
    assert alarm.update(3.0, 0.95, 0.5) == []
    t = [3.05 + 0.05 * i for i in range(8)]
    raised = [a for ti in t for a in alarm.update(ti, 0.95, 0.05)]
    assert [a.level for a in raised] == [Level.STUCK]
    assert raised[0].t_s >= t[0] + alarm.config.persist_s - 1e-9


def test_the_travel_stage_tells_the_alarms_when_the_wheels_stand():
    """SlipWatch calls the alarms' ``undefined`` on every line whose slip is not defined."""
    calls = []

    class Spy(StuckAlarm):
        def undefined(self) -> None:
            calls.append(True)
            super().undefined()

    watch = SlipWatch(TravelConfig())
    watch.alarm = Spy()
    watch.update(TravelEstimate(0.0, 0.0, 0.0, SIGMA_M, True), V * DT, V)
    watch.update(TravelEstimate(DT, V * DT, V * DT, SIGMA_M, True), V * DT, V)
    assert calls == []
    watch.update(TravelEstimate(2 * DT, V * DT, 0.0, SIGMA_M, True), 0.0, 0.0)
    assert calls == [True]
