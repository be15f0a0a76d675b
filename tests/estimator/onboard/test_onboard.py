"""The onboard program: config loading, the sweep controller, the main loop over fake drivers."""

from __future__ import annotations

import itertools
import math
from typing import ClassVar

import numpy as np
import pytest

from estimator.errors import ConfigError, PortError
from estimator.onboard.app import OnboardApp
from estimator.onboard.config import (
    CanConfig,
    LrfDeviceConfig,
    OnboardConfig,
    PlanConfig,
    config_from_dict,
    load_config,
)
from estimator.onboard.controller import Drive, SweepController, TiltMove
from estimator.onboard.results import load_lines, load_reconstruction, load_summary
from estimator.protocols.samples import AttitudeSample, ScanLine, TiltSample, WheelSample
from firmware_sim.backends import flat_floor_ranges_mm

PLAN = PlanConfig(reference_end_deg=55.0, start_deg=60.0, end_deg=45.0, moving_s=2.0, speed_m_s=0.02)


def test_config_loads_and_names_bad_fields(tmp_path):
    path = tmp_path / "onboard.toml"
    path.write_text('[lrf]\nurl = "socket://127.0.0.1:10940"\n[can]\ninterface = "slcan"\n'
                    'channel = "/tmp/can"\nwheels = ["FR", "RL", "RR"]\n[output]\ndir = "out"\n'
                    '[plan]\nmoving_s = 3.0\n')
    cfg = load_config(path)
    assert cfg.can.wheels == ("FR", "RL", "RR") and cfg.plan.moving_s == 3.0
    with pytest.raises(ConfigError, match=r"<config>: can\.interface: 'kvaser' is not a valid choice"):
        config_from_dict({"lrf": {"url": "loop://"}, "can": {"interface": "kvaser", "channel": "x"},
                          "output": {"dir": "o"}})
    with pytest.raises(ConfigError, match=r"lrf\.baud: unknown key; valid keys: url, timeout_s"):
        config_from_dict({"lrf": {"url": "loop://", "baud": 1},
                          "can": {"interface": "virtual", "channel": "x"}, "output": {"dir": "o"}})
    with pytest.raises(ConfigError, match=r"PlanConfig: end_deg: 50.0: a sweep needs"):
        PlanConfig(start_deg=50.0, end_deg=50.0)
    devices = {"lrf": {"url": "loop://"}, "can": {"interface": "virtual", "channel": "x"},
               "output": {"dir": "o"}}
    refined = config_from_dict({**devices, "estimator": {"refine_attitude": True, "attitude_sigma_deg": 1.2}})
    assert refined.estimator.refine_attitude and refined.estimator.attitude_sigma_deg == 1.2
    with pytest.raises(ConfigError, match=r"refine_attitude: expected a boolean .*got string 'yes'"):
        config_from_dict({**devices, "estimator": {"refine_attitude": "yes"}})
    with pytest.raises(ConfigError, match=r"estimator\.attitude_sigma_deg: -1 is out of range"):
        config_from_dict({**devices, "estimator": {"attitude_sigma_deg": -1}})


def test_config_reports_every_problem_of_the_file_in_one_style(tmp_path):
    path = tmp_path / "onboard.toml"
    path.write_text('[lrf]\nurl = "loop://"\ncluster = 0\n[can]\ninterface = "virtual"\nchannel = "x"\n'
                    'wheels = ["FL", "XX"]\n[output]\ndir = "o"\n[estimator]\naverage_attitude = "false"\n'
                    'odometry = "gps"\n[slip]\nmatcher = "M3"\n[onboard]\npoll = 1\n[radio]\n',
                    encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    text = str(info.value)
    assert text.startswith(f"{path}: 7 problems")
    for expect in ("radio: unknown table", "lrf.cluster: 0 is out of range; allowed 1 <= value <= 99",
                   "can.wheels: ['FL', 'XX']: expected distinct names out of FL, FR, RL, RR",
                   "estimator.average_attitude: expected a boolean (true or false), got string 'false'",
                   "estimator.odometry: 'gps' is not a valid choice; allowed: 'body_forward', 'horizontal'",
                   "slip.matcher: 'M3' is not a valid choice", "onboard.poll: unknown key"):
        assert f"{path}: {expect}" in text, expect
    with pytest.raises(ConfigError, match=r"output: missing required table"):
        config_from_dict({"lrf": {"url": "loop://"}, "can": {"interface": "virtual", "channel": "x"}})


class MotorSim:
    """A rate-limited tilt angle in device time (the fakes' shared world)."""

    def __init__(self) -> None:
        self.t_s, self.angle, self.target, self.rate = 0.0, 90.0, 90.0, 7.0
        self.speed = 0.0
        self.travel = 0.0
        self.history = [(0.0, 90.0)]

    def angle_at(self, t_s: float) -> float:
        ts, angles = zip(*self.history, strict=True)
        return float(np.interp(t_s, ts, angles))

    def advance(self, dt: float) -> None:
        step = self.rate * dt
        delta = self.target - self.angle
        self.angle = self.target if abs(delta) <= step else self.angle + math.copysign(step, delta)
        self.travel += self.speed * dt
        self.t_s += dt
        self.history.append((self.t_s, self.angle))


def test_controller_runs_the_plan_in_order():
    ctl, motor = SweepController(PLAN), MotorSim()
    commands = ctl.start()
    assert commands == [Drive(0.0), TiltMove(90.0, 7.0)]
    seen = []
    while not ctl.done and motor.t_s < 60:
        motor.advance(0.02)
        for cmd in ctl.on_tilt(TiltSample(motor.t_s, math.radians(motor.angle))):
            seen.append(cmd)
            if isinstance(cmd, TiltMove):
                motor.target, motor.rate = cmd.target_deg, cmd.rate_deg_s
    assert seen[0] == TiltMove(55.0, 7.0) and seen[1] == TiltMove(60.0, 7.0)
    assert seen[2:4] == [Drive(0.02), TiltMove(45.0, 7.0)] and seen[-1] == Drive(0.0)
    ref, back, moving = (ctl.intervals[k] for k in ("reference", "return", "moving"))
    assert ref[1] - ref[0] == pytest.approx(35 / 7 + 0.2, abs=0.05)
    assert back[1] - back[0] == pytest.approx(5 / 7 + 0.2, abs=0.05)
    assert moving[1] - moving[0] == pytest.approx(2.0, abs=0.021)
    assert ctl.phase_of_line(ref[0] + 1.0) == "reference" and ctl.phase_of_line(back[0] + 0.1) == "return"


def test_controller_nods_between_start_and_end_while_driving():
    plan = PlanConfig(reference=False, moving="nod", start_deg=35.0, end_deg=50.0, moving_s=10.0)
    ctl, motor = SweepController(plan), MotorSim()
    seen = []
    for cmd in ctl.start():
        if isinstance(cmd, TiltMove):
            motor.target, motor.rate = cmd.target_deg, cmd.rate_deg_s
    while not ctl.done and motor.t_s < 60:
        motor.advance(0.02)
        for cmd in ctl.on_tilt(TiltSample(motor.t_s, math.radians(motor.angle))):
            seen.append((motor.t_s, cmd))
            if isinstance(cmd, TiltMove):
                motor.target, motor.rate = cmd.target_deg, cmd.rate_deg_s
    moves = [c.target_deg for _, c in seen if isinstance(c, TiltMove)]
    assert moves == [50.0, 35.0, 50.0, 35.0, 50.0]
    t0, t1 = ctl.intervals["moving"]
    assert t1 - t0 == pytest.approx(10.0, abs=0.021)
    turns = [t - t0 for t, c in seen if isinstance(c, TiltMove)][1:]
    np.testing.assert_allclose(turns, [15 / 7 * k for k in (1, 2, 3, 4)], atol=0.05)
    ts = np.arange(t0, t1, 0.05)
    angles = np.array([motor.angle_at(t) for t in ts])
    assert angles.min() >= 35.0 - 1e-9 and angles.max() <= 50.0 + 1e-9
    with pytest.raises(ConfigError, match=r"end_deg: 40.0: a nod needs end_deg != start_deg"):
        PlanConfig(moving="nod", start_deg=40.0, end_deg=40.0)
    with pytest.raises(ConfigError, match=r"moving: 'wobble' is not a valid choice.*'nod'"):
        PlanConfig(moving="wobble")


def test_controller_nods_on_after_a_new_reference_taken_mid_nod():
    plan = PlanConfig(reference_start_deg=60.0, reference_end_deg=55.0, moving="nod", start_deg=35.0,
                      end_deg=50.0, moving_s=12.0)
    ctl, motor = SweepController(plan), MotorSim()
    seen: list = []

    def apply(cmds, t_s):
        for cmd in cmds:
            seen.append((t_s, cmd))
            if isinstance(cmd, TiltMove):
                motor.target, motor.rate = cmd.target_deg, cmd.rate_deg_s

    apply(ctl.start(), 0.0)
    while not ctl.done and motor.t_s < 120:
        motor.advance(0.02)
        apply(ctl.on_tilt(TiltSample(motor.t_s, math.radians(motor.angle))), motor.t_s)
        nodding_back = ctl.phase == "moving" and motor.target == 35.0 and motor.angle < 45.0
        if ctl.references == 0 and nodding_back:
            apply(ctl.new_reference(), motor.t_s)
    assert ctl.references == 1 and ctl.done
    resumed = ctl.intervals["moving"][0]
    moves = [c.target_deg for t, c in seen if isinstance(c, TiltMove) and t >= resumed]
    # about 9 s of moving time remain, a turn every 15 / 7 s: the nod goes on between its two ends
    assert len(moves) >= 4 and moves[0] == 50.0, moves
    assert all({a, b} == {35.0, 50.0} for a, b in itertools.pairwise(moves)), moves


def test_controller_stands_the_wheels_in_the_plan_stops():
    plan = PlanConfig(reference=False, moving="hold", start_deg=45.0, moving_s=6.0, stops=((2.0, 3.5),))
    ctl, motor = SweepController(plan), MotorSim()
    for cmd in ctl.start():
        if isinstance(cmd, TiltMove):
            motor.target, motor.rate = cmd.target_deg, cmd.rate_deg_s
    drives = []
    while not ctl.done and motor.t_s < 60:
        motor.advance(0.02)
        cmds = ctl.on_tilt(TiltSample(motor.t_s, math.radians(motor.angle)))
        drives += [(motor.t_s, c.speed_m_s) for c in cmds if isinstance(c, Drive)]
    t0 = ctl.intervals["moving"][0]
    assert [v for _, v in drives] == [0.02, 0.0, 0.02, 0.0]
    assert [t - t0 for t, _ in drives[1:3]] == pytest.approx([2.0, 3.5], abs=0.021)
    with pytest.raises(ConfigError, match=r"PlanConfig: stops: entry 0 \(3.0, 2.0\): stands need start"):
        PlanConfig(stops=((3.0, 2.0),))


class FakeCan:
    """CanDevices stand-in: 50 Hz attitude (level), tilt and wheel samples from the MotorSim."""

    def __init__(self, motor: MotorSim, fail_at_poll: int | None = None) -> None:
        self.motor, self.polls, self.fail_at_poll = motor, 0, fail_at_poll
        self.stats = {"frames": 0}
        self.amu_on = False

    def start_amu(self) -> None:
        self.amu_on = True

    def stop_amu(self) -> None:
        self.amu_on = False

    def command_tilt(self, target_deg: float, rate_deg_s: float) -> None:
        self.motor.target, self.motor.rate = target_deg, rate_deg_s

    def command_wheels(self, speed_m_s: float) -> None:
        self.motor.speed = speed_m_s

    def poll(self, timeout_s: float = 0.0) -> list:
        self.polls += 1
        if self.polls == self.fail_at_poll:
            raise PortError("can: port vanished (test)")
        self.motor.advance(0.02)
        t, m = self.motor.t_s, self.motor
        counts = int(m.travel / (2 * math.pi * 0.091) * 4096)
        self.stats["frames"] += 3
        return [AttitudeSample(t, 0.0, 0.0, 0.0), TiltSample(t, math.radians(m.angle)),
                WheelSample(t, (counts,) * 4)]


class FakeLrf:
    """ScipDriver stand-in: a line every 50 ms of the motor's time, the flat floor at the current tilt."""

    def __init__(self, motor: MotorSim) -> None:
        self.motor, self.next_t, self.stats = motor, 0.0, {"lines": 0}

    def start_stream(self, start: int = 0, end: int = 760, cluster: int = 1) -> None:
        self.streaming = True

    def stop(self) -> None:
        self.streaming = False

    def poll(self) -> list[ScanLine]:
        out = []
        while self.next_t + 0.05 <= self.motor.t_s - 0.04:
            out.append(ScanLine(self.next_t, flat_floor_ranges_mm(self.motor.angle_at(self.next_t + 0.013))))
            self.next_t += 0.05
        self.stats["lines"] += len(out)
        return out


def _cfg(tmp_path) -> OnboardConfig:
    return OnboardConfig(LrfDeviceConfig("loop://"), CanConfig("virtual", "test"), str(tmp_path / "out"),
                         plan=PLAN, poll_s=0.0)


def test_main_loop_writes_flat_reconstruction_and_survives_a_fault(tmp_path):
    motor = MotorSim()
    app = OnboardApp(_cfg(tmp_path), FakeLrf(motor), FakeCan(motor, fail_at_poll=100))
    summary = app.run()
    out = tmp_path / "out"
    assert summary["plan_done"] and summary["device_errors"] == 1
    assert load_summary(out)["device_errors"] == 1
    ref, mov = load_lines(out, "reference"), load_lines(out, "moving")
    assert len(ref["t_s"]) >= 100 and len(mov["t_s"]) >= 38
    recon = load_reconstruction(out, "moving")
    z = recon["compensated"][:, 2]
    assert len(z) > 10000 and np.max(np.abs(z)) < 0.01
    assert mov["travel_m"][-1] == pytest.approx(0.02 * 2.0, abs=0.005)
    assert np.all(np.diff(mov["tilt_rad"]) < 0)


def test_stop_event_ends_the_run_and_still_writes(tmp_path):
    motor = MotorSim()
    app = OnboardApp(_cfg(tmp_path), FakeLrf(motor), FakeCan(motor))
    for _ in range(200):
        app.step() if app.controller.phase != "idle" else app._send(app.controller.start())
    app.stop_event.set()
    summary = app.run()
    assert summary["stopped_by"] == "signal" and not summary["plan_done"]
    assert motor.speed == 0.0
    assert (tmp_path / "out" / "summary.json").exists()


def test_device_stats_of_a_dataclass_a_dict_or_none():
    from dataclasses import dataclass
    from types import SimpleNamespace

    from estimator.onboard.devices import device_stats
    from estimator.onboard.ground.telemetry_out import health_counters
    from estimator.onboard.ports import Counters, OnboardStatus

    @dataclass
    class Stats:
        frames: int = 7
        bad_frames: int = 2

    assert device_stats(SimpleNamespace(stats=Stats())) == {"frames": 7, "bad_frames": 2}
    assert device_stats(SimpleNamespace(stats={"reconnects": 1})) == {"reconnects": 1}
    assert device_stats(object()) == {}
    lrf = SimpleNamespace(stats={"dropped_checksum": 3, "dropped_truncated": 1})
    status = OnboardStatus(Counters(samples=5), {}, 0, 0, device_stats(lrf), device_stats(SimpleNamespace(
        stats=Stats())))
    health = health_counters(status)  # the health packet and the summary read the drivers the same way
    assert health["can_frames"] == 7 and health["can_bad_frames"] == 2 and health["lrf_checksum_errors"] == 4


def test_a_pass_gives_the_line_results_a_budget_and_the_rest_wait_in_order(tmp_path):
    """A host too slow for its lines (each clock read 30 ms later) still reads its devices every pass: a pass
    takes the line results for COLLECT_BUDGET_S at most; every line ends in the same results."""
    from estimator.onboard.app import COLLECT_BUDGET_S

    class Slow(OnboardApp):
        waited: ClassVar[list[int]] = []

        def step(self) -> None:
            super().step()
            self.waited.append(len(self._results))

    plain = OnboardApp(_cfg(tmp_path / "plain"), *_fakes()).run()
    slow = Slow(_cfg(tmp_path / "slow"), *_fakes())
    ticks = iter(range(10**9))
    slow.monotonic = lambda: 0.06 * next(ticks)  # past the budget at each read: one result a pass
    assert COLLECT_BUDGET_S < 0.06
    summary = slow.run()
    assert max(slow.waited) > 0, "results waited for later passes"
    assert summary["lines_processed"] == plain["lines_processed"]
    assert summary["line_accounting"]["used"] == plain["line_accounting"]["used"]


class BurstCan(FakeCan):
    """Five polls' worth of samples each poll (a host that reads its port seldom): two lines a pass."""

    def poll(self, timeout_s: float = 0.0) -> list:
        out: list = []
        for _ in range(5):
            out += super().poll(timeout_s)
        return out


def _fakes() -> tuple[FakeLrf, FakeCan]:
    motor = MotorSim()
    return FakeLrf(motor), BurstCan(motor)
