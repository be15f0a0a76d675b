"""The tilt schedule: the moving nod narrowed to the near ground while the stuck risk is high, then wide."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.onboard.config import PlanConfig, TiltScheduleConfig, config_from_dict
from estimator.onboard.controller import SweepController, TiltMove
from estimator.onboard.tilt_schedule import TiltSchedule
from estimator.protocols.samples import TiltSample
from estimator.slip.alarms import Alarm, Level
from tests.alarms import REPORTED_ALARMS

WIDE = (35.0, 50.0)
DEVICES = {"lrf": {"url": "loop://"}, "can": {"interface": "virtual", "channel": "x"}, "output": {"dir": "o"}}
NOD = {"plan": {"moving": "nod", "start_deg": 35.0, "end_deg": 50.0}, "slip": {"enabled": True}}


def _alarm(t_s: float, level: Level) -> Alarm:
    return Alarm(t_s, level, 0.4, 0.3, 0.05)


def _feed(schedule: TiltSchedule, levels: dict[float, Level], t_end_s: float, dt: float = 0.05) -> list:
    """Lines every dt; at each time of ``levels`` the alarm changes to that level. The nod changes seen."""
    out = []
    for k in range(round(t_end_s / dt) + 1):
        t = round(k * dt, 6)
        alarms = [_alarm(t, levels[t])] if t in levels else []
        if (nod := schedule.update(t, alarms)) is not None:
            out.append((t, nod))
    return out


def test_the_nod_narrows_when_the_risk_rises_and_widens_when_it_falls():
    schedule = TiltSchedule(TiltScheduleConfig(enabled=True, min_hold_s=5.0, widen_after_s=2.0), WIDE)
    assert schedule.nod == WIDE
    changes = _feed(schedule, {3.0: Level.CAUTION, 4.0: Level.WARNING, 6.0: Level.CAUTION, 7.0: Level.NONE},
                    20.0)
    # narrowed at the caution itself; the risk below caution from 7 s: 2 s later, the hold (5 s) is past
    assert changes == [(3.0, (35.0, 20.0)), (9.0, WIDE)]
    assert [(c.t_s, c.narrow, c.level) for c in schedule.changes] == [(3.0, True, Level.CAUTION),
                                                                       (9.0, False, Level.NONE)]
    assert schedule.narrow_s(20.0) == pytest.approx(6.0)
    assert {k: v for k, v in schedule.summary()["changes"][0].items() if k != "commanded_s"} == {
        "t_s": 3.0, "narrow": True, "level": "caution"}


def test_the_narrow_nod_holds_its_minimum_time_and_a_flickering_risk_does_not_chatter():
    schedule = TiltSchedule(TiltScheduleConfig(enabled=True, min_hold_s=5.0, widen_after_s=2.0), WIDE)
    flicker = {round(1.0 + 0.6 * k, 6): (Level.CAUTION if k % 2 == 0 else Level.NONE) for k in range(10)}
    changes = _feed(schedule, flicker, 30.0)
    # the caution rises and clears every 0.6 s from 1 s, the last clear at 6.4 s: one narrowing, one widening
    assert changes == [(1.0, (35.0, 20.0)), (8.4, WIDE)], changes
    short = TiltSchedule(TiltScheduleConfig(enabled=True, min_hold_s=8.0, widen_after_s=1.0), WIDE)
    assert _feed(short, {1.0: Level.CAUTION, 2.0: Level.NONE}, 20.0) == [(1.0, (35.0, 20.0)), (9.0, WIDE)]


def test_the_schedule_narrows_only_from_its_level():
    schedule = TiltSchedule(TiltScheduleConfig(enabled=True, narrow_at="warning"), WIDE)
    assert _feed(schedule, {1.0: Level.CAUTION, 5.0: Level.NONE}, 10.0) == []
    assert _feed(schedule, {10.5: Level.WARNING}, 12.0)[0] == (10.5, (35.0, 20.0))
    schedule.reset(12.0)
    assert schedule.nod == WIDE and schedule.changes[-1].narrow is False


def test_bad_schedule_config_names_the_key_and_what_is_allowed():
    assert config_from_dict(DEVICES).tilt_schedule.enabled is False  # off by default
    cfg = config_from_dict({**DEVICES, **NOD, "tilt_schedule": {"enabled": True, "min_hold_s": 3.0}})
    assert cfg.tilt_schedule.enabled and cfg.tilt_schedule.min_hold_s == 3.0
    bad = [({"tilt_schedule": {"enabled": True}},
            ["tilt_schedule.enabled: true needs [plan] moving = 'nod' (it narrows the moving nod); moving is "
             "'sweep'", "tilt_schedule.enabled: true needs [slip] enabled = true"]),
           ({**NOD, "tilt_schedule": {"near_start_deg": 10.0}},
            ["tilt_schedule.near_start_deg: 10.0 is out of range; allowed 20 <= value <= 90"]),
           ({**NOD, "tilt_schedule": {"narrow_at": "high"}},
            ["tilt_schedule.narrow_at: 'high' is not a valid choice; allowed: 'caution', 'warning', "
             "'stuck'"]),
           ({**NOD, "tilt_schedule": {"near_end_deg": 35.0}},
            ["tilt_schedule.near_end_deg: 35.0: the narrow nod needs near_end_deg != near_start_deg"]),
           ({**NOD, "tilt_schedule": {"min_hold_s": -1}},
            ["tilt_schedule.min_hold_s: -1 is out of range; allowed 0 <= value <= 600"]),
           ({"plan": {**NOD["plan"], "reference_end_deg": 25.0}, "slip": {"enabled": True},
             "tilt_schedule": {"enabled": True}},
            ["tilt_schedule.near_end_deg: 20.0: outside the reference sweep; allowed 25.0 <= value <= 90.0"]),
           ({**NOD, "tilt_schedule": {"enable": True}},
            ["tilt_schedule.enable: unknown key; valid keys: enabled"])]
    for tables, messages in bad:
        with pytest.raises(ConfigError) as info:
            config_from_dict({**DEVICES, **tables}, "onboard.toml")
        for message in messages:
            assert f"onboard.toml: {message}" in str(info.value), (message, str(info.value))


class Tilt:
    """A rate-limited tilt motor in device time."""

    def __init__(self, angle: float) -> None:
        self.t_s, self.angle, self.target, self.rate = 0.0, angle, angle, 7.0
        self.history: list[tuple[float, float]] = []

    def apply(self, commands: list) -> None:
        for cmd in commands:
            if isinstance(cmd, TiltMove):
                self.target, self.rate = cmd.target_deg, cmd.rate_deg_s

    def step(self, dt: float = 0.02) -> TiltSample:
        delta, move = self.target - self.angle, self.rate * dt
        self.angle = self.target if abs(delta) <= move else self.angle + math.copysign(move, delta)
        self.t_s += dt
        self.history.append((self.t_s, self.angle))
        return TiltSample(self.t_s, math.radians(self.angle))


def test_the_controller_plays_the_narrow_nod_then_the_plan_nod_again():
    plan = PlanConfig(reference=False, moving="nod", start_deg=35.0, end_deg=50.0, moving_s=30.0)
    ctl, tilt = SweepController(plan), Tilt(35.0)
    assert ctl.set_nod(35.0, 20.0) == []  # not moving yet: nothing changes
    tilt.apply(ctl.start())
    while ctl.phase != "moving":
        tilt.apply(ctl.on_tilt(tilt.step()))
    t0, narrowed, widened = ctl.intervals["moving"][0], None, None
    while not ctl.done:
        sample = tilt.step()
        tilt.apply(ctl.on_tilt(sample))
        if narrowed is None and sample.t_s - t0 >= 3.0:  # on its way up to 50 deg: sent to 20 at once
            narrowed = sample.t_s
            assert ctl.set_nod(35.0, 20.0) == [TiltMove(20.0, 7.0)]
            tilt.apply([TiltMove(20.0, 7.0)])
        if widened is None and sample.t_s - t0 >= 18.0:
            widened = sample.t_s
            tilt.apply(ctl.set_nod(35.0, 50.0))
    ts, angles = np.array(tilt.history).T
    narrow = angles[(ts > narrowed + 3.5) & (ts < widened)]
    assert narrow.min() == pytest.approx(20.0, abs=0.2) and narrow.max() == pytest.approx(35.0, abs=0.2)
    wide = angles[ts > widened + 5.0]
    assert wide.min() == pytest.approx(35.0, abs=0.2) and wide.max() == pytest.approx(50.0, abs=0.2)
    assert ctl.tilt_retries == 0


@pytest.fixture(scope="module")
def stuck_release_run():
    """slip_stuck_release (the slip 0 -> 0.95 at 5 s, back to 0 at 13 s) in direct mode, the schedule on.

    The alarms judge the reported filter here (the schedule's mechanics are under test, not the alarms): with
    their own filter, the default, this run raises a false warning after the release (onboard 30.05 s), and
    the nod narrowed from caution does not widen again before the end (docs/results/slip.md, the alarms'
    own filter)."""
    from scenarios.format.loader import load_scenario
    from scenarios.runners.direct import simulate_run

    scn = load_scenario("slip_stuck_release")
    direct = simulate_run(scn, onboard_tables={"tilt_schedule": {"enabled": True}, "alarm": REPORTED_ALARMS})
    try:
        lrf = direct.bench.world.truth.channel("lrf", keys=["t", "tilt_deg"])
    finally:
        direct.bench.close()
    return direct, np.asarray(lrf["t"], float), np.asarray(lrf["tilt_deg"], float).reshape(len(lrf["t"]), -1)


def test_a_direct_run_with_the_schedule_narrows_its_tilt_and_widens_it_again(stuck_release_run):
    direct, t_lines, tilt_steps = stuck_release_run
    summary = direct.onboard
    assert summary["plan_done"] and summary["lines_lost"] == 0 and direct.records
    changes = summary["tilt_schedule"]["changes"]
    assert [c["narrow"] for c in changes] == [True, False], changes
    narrowed, widened = changes[0]["t_s"], changes[1]["t_s"]
    t0, t1 = summary["phases"]["moving"]
    assert t0 < narrowed < widened < t1
    tilt = tilt_steps.mean(axis=1)  # the sensor's true tilt over each line (the bench's truth)
    before = tilt[(t_lines > t0 + 0.5) & (t_lines < narrowed)]
    assert before.min() >= 35.0 - 0.5 and before.max() <= 50.0 + 0.5
    narrow = tilt[(t_lines > narrowed + 4.5) & (t_lines < widened)]  # 4.3 s at most to reach 20 deg
    assert narrow.size and narrow.min() <= 21.0 and narrow.max() <= 35.0 + 0.5
    after = tilt[(t_lines > widened + 3.0) & (t_lines < t1)]
    assert after.size == 0 or after.min() >= 35.0 - 0.5
    moving = direct.output.lines["moving"]  # the onboard's own tilt samples, paired with its lines
    seen = np.degrees([line.tilt_rad for line in moving if narrowed + 4.5 < line.t_s < widened])
    assert seen.size and seen.min() <= 21.0 and seen.max() <= 35.5
