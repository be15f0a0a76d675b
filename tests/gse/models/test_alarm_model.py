"""The alarm model: ISA-18.2 states, latch, acknowledge (all), shelving with expiry, suppression, stale."""

import math

import pytest

from estimator.errors import ConfigError
from gse.models.alarms import AlarmModel, AlarmState

C, W, S = ("slip", 1), ("slip", 2), ("slip", 3)


def raise_to(model, t, level, value, thr, now=0.0, sigma=0.02):
    model.on_event(t, level, value, thr, sigma, now_s=now)


def test_a_raised_alarm_is_unacknowledged_with_its_value_threshold_and_since():
    m = AlarmModel()
    raise_to(m, 10.0, 1, 0.31, 0.3)
    (a,) = m.shown()
    assert a.state is AlarmState.UNACK
    assert (a.value, a.threshold, a.sigma, a.since_t_s) == (0.31, 0.3, 0.02, 10.0)
    assert "0.310 >= 0.300" in a.text()
    m.on_telemetry(13.0, now_s=1.0)                  # a counters packet: the level is not judged by it
    assert a.persistence_s() == pytest.approx(0.0)
    m.on_level(12.5, 1, 0.35, now_s=1.0)             # a state packet still at caution
    assert a.persistence_s() == pytest.approx(2.5)


def test_latch_until_acknowledged_even_after_the_slip_falls():
    m = AlarmModel()
    raise_to(m, 10.0, 1, 0.31, 0.3)
    raise_to(m, 14.0, 0, 0.2, 0.25)           # the onboard cleared it
    (a,) = m.shown()
    assert a.state is AlarmState.RTN_UNACK    # still shown: latched
    assert a.persistence_s() == pytest.approx(4.0)
    assert m.acknowledge(C, now_s=1.0)
    assert m.shown() == []                    # normal: gone to the history
    assert [e.event for e in m.history.entries] == ["raised", "cleared", "acknowledged"]


def test_acknowledged_in_alarm_stays_until_it_clears():
    m = AlarmModel()
    raise_to(m, 1.0, 1, 0.31, 0.3)
    assert m.acknowledge(C, 0.0)
    assert not m.acknowledge(C, 0.0)          # a second ack is nothing to send
    assert m.shown()[0].state is AlarmState.ACKED
    m.on_level(3.0, 0, 0.1, 0.5)
    assert m.shown() == []


def test_higher_level_suppresses_the_lower_and_ack_all_takes_them_all():
    m = AlarmModel()
    raise_to(m, 1.0, 1, 0.31, 0.3)
    raise_to(m, 2.0, 2, 0.52, 0.5)
    raise_to(m, 3.0, 3, 0.91, 0.9)
    states = {a.level: a.state for a in m.shown()}
    assert states == {3: AlarmState.UNACK, 2: AlarmState.SUPPRESSED, 1: AlarmState.SUPPRESSED}
    assert sorted(m.acknowledge_all(0.0)) == [C, W, S]
    raise_to(m, 5.0, 1, 0.4, 0.85)           # stuck and warning fall; caution holds
    assert {a.level: a.state for a in m.shown()} == {1: AlarmState.ACKED}


def test_jump_past_lower_levels_raises_them_with_known_thresholds():
    m = AlarmModel(suppress_lower=False)
    raise_to(m, 1.0, 1, 0.31, 0.3)
    m.acknowledge(C, 0.0)
    raise_to(m, 2.0, 0, 0.1, 0.25)
    raise_to(m, 3.0, 2, 0.6, 0.5)
    shown = {a.level: a for a in m.shown()}
    assert shown[1].threshold == 0.3 and shown[1].since_t_s == 3.0 and shown[1].state is AlarmState.UNACK
    assert [r["note"] for r in m.raised_summary()][-2:] == ["implied by a higher level", ""]
    assert math.isfinite(shown[2].threshold)


def test_reraise_while_latched_counts_again_and_needs_a_new_ack():
    m = AlarmModel()
    raise_to(m, 1.0, 1, 0.31, 0.3)
    raise_to(m, 2.0, 0, 0.2, 0.25)
    raise_to(m, 4.0, 1, 0.33, 0.3)
    (a,) = m.shown()
    assert a.count == 2 and a.since_t_s == 4.0 and a.state is AlarmState.UNACK
    assert len(m.raised_summary()) == 2


def test_shelving_hides_until_expiry_then_returns_in_its_state():
    m = AlarmModel()
    raise_to(m, 1.0, 1, 0.35, 0.3, now=100.0)
    m.shelve(C, 30.0, now_s=100.0)
    assert m.shown()[0].state is AlarmState.SHELVED
    assert m.acknowledge_all(101.0) == []     # shelved alarms are not acknowledged by "all"
    raise_to(m, 2.0, 0, 0.1, 0.25, now=110.0)
    m.tick(129.9)
    assert m.shown()[0].state is AlarmState.SHELVED
    m.tick(130.0)
    assert m.shown()[0].state is AlarmState.RTN_UNACK
    assert "shelf expired" in [e.event for e in m.history.entries]


def test_shelve_refuses_bad_duration_and_unknown_alarm():
    m = AlarmModel()
    raise_to(m, 1.0, 1, 0.31, 0.3)
    with pytest.raises(ConfigError, match=r"shelve: duration_s: -1.0 is out of range; allowed 0 < value"):
        m.shelve(C, -1.0, 0.0)
    with pytest.raises(KeyError, match="no alarm"):
        m.shelve(S, 10.0, 0.0)


def test_stale_after_the_set_time_and_fresh_again_on_telemetry():
    m = AlarmModel(stale_after_s=2.0)
    m.on_telemetry(5.0, now_s=10.0)
    m.tick(12.0)
    assert not m.stale
    m.tick(12.01)
    assert m.stale
    m.on_telemetry(5.1, now_s=13.0)
    assert not m.stale
    assert [e.event for e in m.history.entries] == ["stale", "fresh"]
    with pytest.raises(ConfigError, match=r"AlarmModel: stale_after_s: 0 is out of range; allowed 0 < value"):
        AlarmModel(stale_after_s=0)


def test_summary_keeps_each_raise_with_its_values_and_the_state_now():
    m = AlarmModel()
    raise_to(m, 1.0, 1, 0.31, 0.3)
    raise_to(m, 2.0, 2, 0.51, 0.5)
    m.acknowledge_all(0.0)
    raise_to(m, 9.0, 0, 0.1, 0.25)
    rows = m.raised_summary()
    assert [(r["name"], r["t_s"], r["value"], r["threshold"]) for r in rows] == [
        ("caution", 1.0, 0.31, 0.3), ("warning", 2.0, 0.51, 0.5)]
    assert {r["state"] for r in rows} == {"normal"}
