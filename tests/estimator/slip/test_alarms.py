"""Stuck-risk alarms: debounce, hysteresis, and detection times on the filtered slip ramp."""

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.slip.alarms import Alarm, AlarmConfig, Level, StuckAlarm
from estimator.slip.travel import TravelConfig
from tests.estimator.slip.test_filter import ramp, run


def test_debounce_and_levels():
    a = StuckAlarm(AlarmConfig(persist_s=0.3))
    assert a.update(0.0, 0.6) == []
    assert a.update(0.2, 0.6) == []
    ev = a.update(0.3, 0.6, 0.01)
    assert ev == [Alarm(0.3, Level.WARNING, 0.6, 0.5, 0.01)]
    assert a.update(0.35, 0.95) == []
    assert a.update(0.7, 0.95)[0].level == Level.STUCK


def test_short_spike_is_ignored():
    a = StuckAlarm()
    events = [e for t in np.arange(0, 2, 0.05) for e in a.update(t, 0.6 if 0.5 <= t < 0.7 else 0.1)]
    assert events == []


def test_clears_with_hysteresis():
    cfg = AlarmConfig(persist_s=0.1, clear_persist_s=0.5, hysteresis=0.05)
    a = StuckAlarm(cfg)
    for t in np.arange(0, 0.5, 0.05):
        a.update(t, 0.35)
    assert a.level == Level.CAUTION
    for t in np.arange(0.5, 2.0, 0.05):
        assert a.update(t, 0.27) == []  # inside the hysteresis band: held
    ev = [e for t in np.arange(2.0, 3.0, 0.05) for e in a.update(t, 0.1)]
    assert [e.level for e in ev] == [Level.NONE]
    assert ev[0].threshold == pytest.approx(0.25)
    assert ev[0].t_s >= 2.0 + 0.5 - 1e-9


def settled(est):
    """The estimates from the first whose sigma is at most alarm_max_sigma (the stage's start-up rule)."""
    max_sigma = TravelConfig().alarm_max_sigma
    first = next(i for i, e in enumerate(est) if e.valid and e.sigma <= max_sigma)
    return est[first:]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ramp_alarm_times(seed):
    _, _, est = run(seed, ramp)
    a = StuckAlarm()
    events = [e for e in (ev for x in settled(est) for ev in a.update(x.t_s, x.slip, x.sigma))]
    first = {lvl: min((e.t_s for e in events if e.level == lvl), default=np.inf) for lvl in Level}
    t_half = 3.0 + 0.5 * 20.0
    t_stuck = 3.0 + 0.9 * 20.0
    assert first[Level.WARNING] <= t_half + 1.0
    assert first[Level.STUCK] <= t_stuck + 1.5
    assert first[Level.WARNING] > t_half - 2.0 and first[Level.STUCK] > t_stuck - 2.0


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_no_alarm_without_slip(seed):
    _, _, est = run(seed, lambda t: 0.0)
    a = StuckAlarm()
    assert [e for x in settled(est) for e in a.update(x.t_s, x.slip, x.sigma)] == []


def test_bad_config():
    with pytest.raises(ConfigError, match="increase"):
        AlarmConfig(warning=0.2)
    with pytest.raises(ConfigError, match="persist_s"):
        AlarmConfig(persist_s=-1.0)


def test_a_level_rises_only_while_the_slip_is_known_well_enough():
    """Above its threshold with a wide std (a restart after a stand), no rise; the same value, sure: rise."""
    a = StuckAlarm(AlarmConfig(rise_max_sigma=0.15))
    assert [e for t in np.arange(0, 2, 0.05) for e in a.update(t, 0.7, 0.3)] == []
    ev = [e for t in np.arange(2, 3, 0.05) for e in a.update(t, 0.7, 0.05)]
    assert [e.level for e in ev] == [Level.WARNING] and ev[0].t_s >= 2.3 - 1e-9
    cleared = [e for t in np.arange(3, 5, 0.05) for e in a.update(t, 0.0, 0.3)]
    assert cleared and cleared[-1].level == Level.NONE  # clearing needs no confidence


def test_a_level_can_rise_on_the_lower_bound():
    a = StuckAlarm(AlarmConfig(rise_sigmas=1.0))
    assert [e.level for t in np.arange(0, 2, 0.05) for e in a.update(t, 0.55, 0.1)] == [Level.CAUTION]
    assert [e.level for t in np.arange(2, 3, 0.05) for e in a.update(t, 0.62, 0.1)] == [Level.WARNING]


def test_a_level_rises_only_when_the_slip_clears_it_by_its_honest_sigmas():
    """stuck_sigmas = 1: a stuck reading of 0.95 with an honest std of 0.1 (the filter overshooting the
    lines) raises the warning only; once the honest std falls to 0.04, stuck rises. The other levels keep
    rising on the slip."""
    a = StuckAlarm(AlarmConfig(stuck_sigmas=1.0))
    ev = [e for t in np.arange(0, 2, 0.05) for e in a.update(t, 0.95, 0.04, (0.95, 0.1))]
    assert [e.level for e in ev] == [Level.STUCK - 1]
    ev = [e for t in np.arange(2, 3, 0.05) for e in a.update(t, 0.95, 0.04, (0.95, 0.04))]
    assert [e.level for e in ev] == [Level.STUCK] and ev[0].t_s >= 2.3 - 1e-9


def test_without_an_honest_sigma_the_evidence_rule_is_the_slip_alone():
    a = StuckAlarm(AlarmConfig(warning_sigmas=2.0))
    assert [e.level for t in np.arange(0, 1, 0.05) for e in a.update(t, 0.6, 0.05)] == [Level.WARNING]
