"""The CUSUM oracle on synthetic line series whose answer is known: a step of the slip at a known travel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimator.slip.alarms import Alarm, AlarmConfig, Level
from scenarios.judging.slip_events import Truth
from scenarios.judging.slip_oracle import (
    Lines,
    alarm_count,
    changes,
    cusum,
    known_change,
    llr,
    oracle_delays,
    oracle_metrics,
    roc_events,
    threshold,
)

CFG = AlarmConfig()
LINE_S = 0.05
V = 0.02
"""2 cm/s: 1 mm of commanded travel per line."""


def truth(points, end_s=30.0, driving=None) -> Truth:
    """A piecewise-linear truth at 100 Hz, its commanded travel at V."""
    t = np.arange(0.0, end_s, 0.01)
    slip = np.interp(t, [p[0] for p in points], [p[1] for p in points])
    drive = np.ones(t.size, bool) if driving is None else driving(t)
    return Truth(t, slip, drive, commanded_m=np.cumsum(np.r_[0.0, np.diff(t) * V * drive[:-1]]))


def lines(tr: Truth, sigma_m: float, seed: int = 0) -> Lines:
    """Lines every 50 ms: the true travel over each (the truth's slip at its end) plus white errors on the
    position, so the per-line travel's errors are differences of them."""
    t = np.arange(LINE_S, tr.t_s[-1], LINE_S)
    cmd = np.interp(t, tr.t_s, tr.commanded_m)
    c = np.diff(np.r_[0.0, cmd])
    pos = np.cumsum((1.0 - tr.at(t)) * c) + np.random.default_rng(seed).normal(0.0, sigma_m, t.size)
    return Lines(t, np.diff(np.r_[0.0, pos]), c)


STEP = [(0.0, 0.0), (10.0, 0.0), (10.0 + 1e-6, 0.7), (30.0, 0.7)]
"""0 -> 0.7 at 10 s (200 mm of commanded travel), at a line's end."""


def test_the_statistic_of_a_clean_change_grows_by_the_known_amount_per_line():
    """On the post-change slip each line adds (s1 - s0)^2 c^2 / (2 sigma^2); on the pre-change one it
    subtracts as much, so the CUSUM stays at 0."""
    c = np.full(10, 1e-3)
    post = llr(Lines(np.arange(10.0), 0.3 * c, c), 0.0, 0.7, 1e-3)
    assert post == pytest.approx(np.full(10, 0.7**2 / 2))
    pre = llr(Lines(np.arange(10.0), c, c), 0.0, 0.7, 1e-3)
    assert cusum(pre) == pytest.approx(np.zeros(10))
    assert cusum(np.r_[pre, post])[-1] == pytest.approx(10 * 0.245)


def test_the_threshold_matches_the_allowed_false_alarms():
    ell = np.random.default_rng(3).normal(-0.2, 1.0, 2000)
    assert alarm_count(ell, threshold(ell, 0)) == 0
    assert threshold(ell, 0) == pytest.approx(cusum(ell).max())
    for k in (1, 3):
        h = threshold(ell, k)
        assert alarm_count(ell, h) <= k < alarm_count(ell, 0.98 * h)


def test_a_clean_step_is_found_on_its_first_changed_line_never_before():
    tr = truth(STEP)
    (delay,) = oracle_delays(lines(tr, 0.0), tr, [], Level.WARNING, CFG, 1e-3)
    # at the end of the one line that carries the change: 0.8 mm after the truth's first sample above 0.5
    assert delay == pytest.approx(0.0008, abs=1e-6)


def test_the_delay_grows_with_the_noise_and_is_never_negative_on_a_step():
    tr = truth(STEP)
    means = []
    for sigma in (0.5e-3, 2e-3, 5e-3):
        d = [oracle_delays(lines(tr, sigma, seed), tr, [], Level.WARNING, CFG, sigma)[0] for seed in range(8)]
        assert min(d) >= 0.0 and all(math.isfinite(v) for v in d)
        means.append(float(np.mean(d)))
    assert means[0] < means[1] < means[2]
    assert means[0] < 0.01 < means[2]  # within 10 mm at 0.5 mm per line, more at 5 mm


def test_the_step_values_are_the_known_change_and_a_ramp_is_centred_on_the_threshold():
    step = truth(STEP)
    assert known_change(step, 10.01, 0.5) == pytest.approx((0.0, 0.7))  # the first sample above
    coarse = Truth(np.arange(0.0, 20.0, 0.02), np.interp(np.arange(0.0, 20.0, 0.02), [0, 4, 4.05, 20],
                                                         [0, 0, 1, 1]), np.ones(1000, bool))
    assert known_change(coarse, 4.04, 0.5) == pytest.approx((0.0, 1.0))  # sampled as 0, 0.4, 0.8, 1
    assert known_change(coarse, 4.06, 0.9) == pytest.approx((0.0, 1.0))
    ramp = truth([(0.0, 0.0), (5.0, 0.0), (25.0, 1.0), (30.0, 1.0)])
    assert known_change(ramp, 15.0, 0.5) == pytest.approx((0.0, 1.0), abs=1e-3)
    assert known_change(ramp, 23.0, 0.9) == pytest.approx((0.8, 1.0), abs=1e-3)
    (ch,) = changes(ramp, Level.STUCK, CFG, 0.05)
    assert ch.start_s == pytest.approx(0.05) and ch.end_s == ch.t_rise_s == pytest.approx(23.0, abs=0.02)


def test_a_ramp_is_found_after_it_passes_the_threshold():
    ramp = truth([(0.0, 0.0), (5.0, 0.0), (25.0, 1.0), (30.0, 1.0)])
    for level in (Level.WARNING, Level.STUCK):
        (d,) = oracle_delays(lines(ramp, 0.0), ramp, [], level, CFG, 1e-3)
        assert 0.0 <= d < 0.005
        noisy = [oracle_delays(lines(ramp, 5e-3, seed), ramp, [], level, CFG, 5e-3)[0] for seed in range(6)]
        assert min(noisy) >= 0.0  # its threshold is learnt on every line before the truth passes


def test_the_onboards_false_alarms_buy_the_oracle_the_same_number():
    """With a false warning of the onboard before the step, the oracle may raise one too: its threshold is
    lower, so it finds the step no later."""
    tr = truth(STEP)
    ln = lines(tr, 3e-3, 1)
    false = [Alarm(4.0, Level.WARNING, 0.6, 0.5, 0.1), Alarm(5.0, Level.NONE, 0.1, 0.5, 0.1)]
    (strict,) = oracle_delays(ln, tr, [], Level.WARNING, CFG, 3e-3)
    (loose,) = oracle_delays(ln, tr, false, Level.WARNING, CFG, 3e-3)
    assert loose <= strict


def test_a_history_without_the_rise_gives_zero_and_the_noise_is_the_runs_own():
    tr = truth([(0.0, 0.4), (30.0, 0.4)])
    m = oracle_metrics(lines(tr, 2e-3, 2), tr, [], CFG)
    assert m["oracle_warning_delay_m"] == 0.0 and m["oracle_stuck_delay_m"] == 0.0
    assert m["oracle_line_noise_mm"] == pytest.approx(2.0 * math.sqrt(2.0), rel=0.1)  # differences


def test_standing_lines_add_nothing():
    """A stand after the step: no commanded travel, no evidence; the step is found as without it."""
    stand = truth(STEP, driving=lambda t: (t < 10.5) | (t >= 14.0))
    moving = truth(STEP)
    a = oracle_delays(lines(stand, 0.0), stand, [], Level.WARNING, CFG, 1e-3)
    b = oracle_delays(lines(moving, 0.0), moving, [], Level.WARNING, CFG, 1e-3)
    assert a == pytest.approx(b, abs=1e-6)


def test_the_roc_events_trade_false_alarms_for_delay():
    """A lower threshold raises more false alarms on the no-change part and finds the step no later."""
    tr = truth(STEP)
    ln = lines(tr, 4e-3, 5)
    (ev,) = roc_events(ln, tr, [], Level.WARNING, CFG, np.array([0.0, 0.005, 0.02, 10.0]))  # shortfalls, m
    assert ev["s0"] == 0.0 and ev["s1"] == pytest.approx(0.7)
    assert ev["quiet_drive_s"] == pytest.approx(10.0, abs=0.1) and ev["onboard_false"] == 0
    assert ev["onboard_delay_m"] == math.inf  # no alarm given
    assert ev["oracle_false"] == sorted(ev["oracle_false"], reverse=True)
    d = ev["oracle_delays_m"]
    assert d[1] <= d[2] <= d[3] and d[3] == math.inf  # 10 m behind: never within the drive
    assert ev["oracle_false"][2] == 0 and d[2] < math.inf  # 20 mm: quiet before the step, finds it
    assert 0.0 <= ev["oracle_delay_m"] < math.inf
