"""The alarms judge a slip filter of their own: its rate decays, the reported slip is left as it is."""

import math

import numpy as np

from estimator.onboard.slip_stage import load_records, record_arrays
from estimator.slip.alarms import AlarmConfig
from estimator.slip.filter import SlipFilterConfig
from estimator.slip.travel import SlipWatch, TravelConfig, TravelRecord
from estimator.slip.travel_estimate import TravelEstimate
from scenarios.slip_research.histories import synthetic_drive, synthetic_run
from tests.alarms import REPORTED_ALARMS

REPORTED = AlarmConfig(**REPORTED_ALARMS)
"""The alarms as they judged the reported filter (before they had one of their own)."""
RISE_TO_08 = [(0.0, 0.0), (10.0, 0.0), (12.0, 0.8), (40.0, 0.8)]
"""A rise to 0.8 over 2 s, held: the reported filter's learnt rate carries it past the stuck level (0.9)."""


def _watch_run(alarm: AlarmConfig, seed: int = 0) -> tuple[list, list, list, SlipWatch]:
    """The reported slip, the alarms' slip and the alarm changes of SlipWatch on RISE_TO_08 (4 mm errors)."""
    d = synthetic_drive(RISE_TO_08, 0.004, seed)
    watch = SlipWatch(TravelConfig(alarm=alarm))
    reported, judged, changes = [], [], []
    for i, t in enumerate(d["t_s"]):
        est = TravelEstimate(float(t), float(d["y_m"][i]), float(d["d_m"][i]), 0.004, True)
        slip, raised = watch.update(est, float(d["d_cmd_m"][i]), float(d["v_cmd_mps"][i]))
        assert watch.alarm_slip is not None
        reported.append(slip.slip)
        judged.append(watch.alarm_slip.slip)
        changes += [(a, watch.alarm_slip.slip) for a in raised]
    return reported, judged, changes, watch


def test_fewer_false_stuck_alarms_on_an_overshoot_and_the_reported_slip_unchanged():
    """On 12 seeds of RISE_TO_08 at 4 mm white errors: pairs with a false stuck alarm, measured 7 when the
    alarms judged the reported filter without the stuck gate, 1 with the defaults (4 with their own filter
    alone, 2 with the gate alone); the reported slip's RMSE the same on every seed."""
    own = [synthetic_run(RISE_TO_08, 0.004, s) for s in range(12)]
    old = [synthetic_run(RISE_TO_08, 0.004, s, alarm=REPORTED) for s in range(12)]
    assert sum(m["false_stuck"] > 0 for m in own) <= 2
    assert sum(m["false_stuck"] > 0 for m in old) >= 5
    assert [m["slip_rmse"] for m in own] == [m["slip_rmse"] for m in old]


def test_the_alarms_carry_their_own_filters_value_and_the_reported_slip_is_the_same_to_the_bit():
    reported, judged, changes, watch = _watch_run(AlarmConfig())
    reported_old, judged_old, _, watch_old = _watch_run(REPORTED)
    assert watch.alarm_filter is not watch.filter
    assert watch_old.alarm_filter is watch_old.filter  # the same settings: one filter serves both
    np.testing.assert_array_equal(reported, reported_old)
    np.testing.assert_array_equal(judged_old, reported_old)
    differ = np.abs(np.array(judged) - np.array(reported))
    assert np.nanmax(differ) > 0.005  # the two filters part on the rise (measured 0.012)
    assert changes and all(math.isclose(a.value, value) for a, value in changes)


def test_a_restart_gives_both_filters_anew():
    watch = SlipWatch(TravelConfig())
    first, first_alarm = watch.filter, watch.alarm_filter
    watch.restart()
    assert watch.filter is not first and watch.alarm_filter is not first_alarm
    assert watch.alarm_filter.config.slip_rate_tau_s == AlarmConfig().slip_rate_tau_s
    assert watch.filter.config == SlipFilterConfig()


def test_the_alarms_slip_is_written_and_read_back(tmp_path):
    from estimator.onboard.atomic import savez_atomic
    from estimator.onboard.slip_stage import TRAVEL_FILE
    from estimator.slip.filter import SlipEstimate

    est = TravelEstimate(1.0, 0.02, 0.001, 0.003, True)
    slip = SlipEstimate(1.0, 0.4, 0.05, 0.012, 0.02, True, filter_sigma=0.04)
    rec = TravelRecord(3, 1.0, est, 0.001, 0.02, slip, (), 0.001, 0.37, 0.06)
    savez_atomic(tmp_path / TRAVEL_FILE, **record_arrays([rec]))
    back = load_records(tmp_path)[0]
    assert (back.alarm_slip, back.alarm_sigma, back.slip.slip) == (0.37, 0.06, 0.4)
