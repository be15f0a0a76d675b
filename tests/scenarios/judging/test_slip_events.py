"""The operator's slip criteria on hand-made histories: jumps, RMSE, rise and clear delays, false alarms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimator.slip.alarms import Alarm, AlarmConfig, Level
from scenarios.judging.slip_events import (
    Truth,
    clear_delays,
    event_metrics,
    false_alarms,
    jump_times,
    rise_delays,
    slip_rmse,
    truth_from_log,
)

CFG = AlarmConfig()
T = np.arange(0.0, 20.0, 0.02)


def truth(slip, driving=None):
    return Truth(T, np.asarray(slip, float), np.ones(T.size, bool) if driving is None else driving)


def alarm(t, level):
    return Alarm(t, level, 0.0, 0.0, 0.0)


def test_steps_and_restarts_are_jumps_ramps_are_not():
    steps = truth(np.where(T < 5, 0.0, 0.6))
    assert jump_times(steps) == pytest.approx([5.0])
    assert jump_times(truth(np.clip((T - 2) / 10, 0, 1))).size == 0
    stand = (T < 8) | (T >= 10)
    assert jump_times(Truth(T, np.zeros(T.size), stand)) == pytest.approx([10.0])


def test_rmse_leaves_out_after_jumps_and_standing_lines_but_counts_missing_estimates():
    tr = Truth(T, np.where(T < 5, 0.0, 0.6), (T < 12) | (T >= 14))
    t = np.arange(0.0, 20.0, 0.05)
    est = tr.at(t) + 0.03
    est[(t >= 5) & (t < 6.5)] = 0.0  # wrong only inside the window after the jump
    est[(t >= 12) & (t < 14)] = np.nan  # undefined while the wheels stand
    assert slip_rmse(t, est, tr, 3.0) == pytest.approx(0.03)
    est[t > 17] = np.nan
    assert slip_rmse(t, est, tr, 3.0) > 0.3


def test_rise_and_clear_delays_per_event():
    tr = truth(np.where((T >= 5) & (T < 10), 0.6, 0.0))
    alarms = [alarm(5.0, Level.CAUTION), alarm(5.8, Level.WARNING), alarm(11.5, Level.CAUTION),
              alarm(12.0, Level.NONE)]
    assert rise_delays(alarms, tr, Level.WARNING, CFG) == pytest.approx([0.8])
    assert clear_delays(alarms, tr, Level.WARNING, CFG) == pytest.approx([1.5])
    assert clear_delays(alarms, tr, Level.CAUTION, CFG) == pytest.approx([2.0])
    assert rise_delays(alarms[:1], tr, Level.WARNING, CFG) == [math.inf]
    early = [alarm(3.8, Level.WARNING)]
    assert rise_delays(early, tr, Level.WARNING, CFG) == pytest.approx([-1.2])
    assert clear_delays(alarms[:2], tr, Level.WARNING, CFG) == [math.inf]


def test_false_alarm_is_a_rise_the_truth_never_came_near():
    tr = truth(np.where((T >= 5) & (T < 10), 0.6, 0.0))
    assert false_alarms([alarm(5.5, Level.WARNING)], tr, CFG) == 0
    assert false_alarms([alarm(3.0, Level.CAUTION)], tr, CFG) == 1
    assert false_alarms([alarm(5.5, Level.STUCK)], tr, CFG) == 1
    assert false_alarms([alarm(11.0, Level.WARNING)], tr, CFG) == 0  # within 2 s of the truth's fall


def test_event_metrics_without_events_hold_vacuously():
    tr = truth(np.full(T.size, 0.1))
    t = np.arange(0.0, 20.0, 0.05)
    m = event_metrics(t, np.full(t.size, 0.12), [], tr, CFG, 3.0)
    assert m["warning_delay_s"] == 0.0 and m["warning_rises"] == 0 and m["alarm_clears"] == 0
    assert m["false_alarms"] == 0 and m["slip_rmse"] == pytest.approx(0.02)


def rover_log(profile, stop_s=None, stand=None, v=0.05, dt=0.01, end_s=40.0):
    """A truth log: the rover drives at v with the imposed slip profile(t), blocked (no forward travel while
    the wheels turn) from ``stop_s`` on, the wheels standing over ``stand`` = (t0, t1)."""
    t = np.arange(0.0, end_s, dt)
    turning = np.ones_like(t, dtype=bool) if stand is None else ~((t >= stand[0]) & (t < stand[1]))
    s = np.array([profile(x) for x in t])
    cmd = np.cumsum(np.where(turning, v * dt, 0.0))
    moved = np.where(turning, v * dt * (1 - s), 0.0)
    if stop_s is not None:
        moved[t >= stop_s] = 0.0
    return {"t": t, "commanded_m": cmd, "forward_m": np.cumsum(moved), "slip_profile": s}


def test_a_rover_the_terrain_holds_is_stuck_in_the_truth():
    """No slip imposed, but the rover stops at 20 s while its wheels turn: the truth is its own slip (1)
    from then to the end, so a stuck alarm raised at 22 s is right, not false."""
    truth = truth_from_log(rover_log(lambda t: 0.0, stop_s=20.0))
    assert truth.at(np.array([10.0, 19.0]))[0] == 0.0
    assert np.all(truth.at(np.array([21.0, 30.0, 39.9])) > 0.95)
    assert 19.0 < truth.blocked_s < 20.5
    stuck = [Alarm(22.0, Level.STUCK, 0.95, 0.9, 0.05)]
    assert false_alarms(stuck, truth, AlarmConfig()) == 0
    assert false_alarms(stuck, Truth(truth.t_s, np.zeros_like(truth.t_s), truth.driving), AlarmConfig()) == 1


def test_the_imposed_profile_stays_the_truth_where_the_rover_follows_it():
    """Steps 0 -> 0.95 -> 0, a stand with the rover standing, a 0.5 s hold-up: the truth is the profile."""
    def steps(t):
        return 0.95 if 10.0 <= t < 18.0 else 0.0

    for log in (rover_log(steps), rover_log(steps, stand=(25.0, 28.0))):
        truth = truth_from_log(log)
        assert np.array_equal(truth.slip, log["slip_profile"]) and truth.blocked_s == 0.0
    log = rover_log(lambda t: 0.0)
    hold = (log["t"] >= 30.0) & (log["t"] < 30.5)
    log["forward_m"] = np.cumsum(np.where(hold, 0.0, np.diff(np.r_[0.0, log["forward_m"]])))
    assert np.array_equal(truth_from_log(log).slip, log["slip_profile"])


def test_false_alarms_are_counted_by_the_level_they_rose_to():
    tr = truth(np.where((T >= 5) & (T < 10), 0.6, 0.0))
    alarms = [alarm(3.0, Level.CAUTION), alarm(3.5, Level.NONE), alarm(5.5, Level.STUCK),
              alarm(6.0, Level.WARNING), alarm(13.0, Level.NONE), alarm(14.0, Level.WARNING)]
    m = event_metrics(np.arange(0.0, 20.0, 0.05), np.zeros(400), alarms, tr, CFG, 3.0)
    assert (m["false_cautions"], m["false_warnings"], m["false_stuck"]) == (1, 1, 1)
    assert m["false_alarms"] == 3
    assert "warning_delay_m" not in m  # a truth without its commanded travel has no delays in travel


def test_delays_in_travel_are_the_commanded_travel_between_the_truth_and_the_alarm():
    """At 2 cm/s with a stand of 1 s between the step and the warning: the wheels' travel, not the time."""
    driving = (T < 6.0) | (T >= 7.0)
    cmd = np.cumsum(np.r_[0.0, np.diff(T) * 0.02 * driving[:-1]])
    tr = Truth(T, np.where(T >= 5, 0.95, 0.0), driving, commanded_m=cmd)
    alarms = [alarm(7.5, Level.WARNING), alarm(4.9, Level.STUCK)]
    m = event_metrics(np.arange(0.0, 20.0, 0.05), np.zeros(400), alarms[:1], tr, CFG, 3.0)
    assert m["warning_delay_s"] == pytest.approx(2.5) and m["warning_delay_m"] == pytest.approx(0.03)
    assert m["stuck_delay_m"] == math.inf
    early = event_metrics(np.arange(0.0, 20.0, 0.05), np.zeros(400), [alarm(4.8, Level.STUCK)], tr, CFG, 3.0)
    assert early["stuck_delay_m"] == pytest.approx(-0.004)
    assert early["warning_delay_m"] == pytest.approx(-0.004)
