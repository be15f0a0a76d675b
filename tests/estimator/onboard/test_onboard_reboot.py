"""Device faults the onboard judges from what a device shows: a clock that restarts (a reboot), an AMU
that falls silent while the motors report, and a port loss before a watchdog (the first cause first).
The fakes' device time drives an injected onboard clock, so every time here is exact."""

from __future__ import annotations

import dataclasses

import pytest

from estimator.onboard.app import OnboardApp
from estimator.onboard.clocks import REJECT_REASON, DeviceClocks
from estimator.onboard.fault_log import FaultLog, port_losses
from estimator.onboard.watchdog import device_watches
from estimator.protocols.samples import AttitudeSample, ScanLine, TiltSample, WheelSample
from tests.estimator.onboard.test_onboard import FakeCan, FakeLrf, MotorSim, _cfg

START_S = 100.0
"""The onboard's monotonic clock when the fakes' device time is 0."""


def _line(t_s: float) -> ScanLine:
    return ScanLine(t_s, (1000,) * 761)


def test_a_clock_stepping_back_past_the_limit_is_a_reboot_and_cuts_the_poll_there():
    clocks = DeviceClocks(lambda: 12.5)
    kept, cut = clocks.cut_lines([_line(20.0), _line(20.025), _line(20.02), _line(0.3), _line(0.325)])
    assert [line.t_s for line in kept] == [20.0, 20.025, 20.02] and cut == 2  # 5 ms back: out of order only
    assert clocks.reboot is not None and clocks.reboot.device == "lrf"
    assert clocks.reboot.message().startswith("lrf rebooted: its clock restarted at onboard t=12.500 s "
                                              "(device time 20.025 s, then 0.300 s)")
    assert clocks.cut_lines([_line(21.0)]) == ([], 1), "nothing of any device after a reboot"


def test_each_motor_driver_stream_has_its_own_clock_and_the_amu_none():
    clocks = DeviceClocks(lambda: 3.0)
    samples = [TiltSample(30.0, 1.0), WheelSample(5.0, (1, 1, 1, 1)), AttitudeSample(1.0, 0.0, 0.0, 0.0)]
    assert clocks.cut_samples(samples) == (samples, 0)  # the wheels' time behind the tilt's: no reboot
    later = [AttitudeSample(0.0, 0.0, 0.0, 0.0), TiltSample(30.02, 1.0), TiltSample(0.1, 1.0),
             WheelSample(0.1, (1, 1, 1, 1))]
    kept, cut = clocks.cut_samples(later)
    assert kept == later[:2] and cut == 2
    assert clocks.reboot is not None and clocks.reboot.device == "tilt motor driver"


class RebootingLrf(FakeLrf):
    """FakeLrf whose device restarts at ``at_s`` of device time: its stamps start again at 0."""

    def __init__(self, motor: MotorSim, at_s: float) -> None:
        super().__init__(motor)
        self.at_s = at_s

    def poll(self) -> list[ScanLine]:
        lines = super().poll()
        at = self.at_s
        return [dataclasses.replace(ln, t_s=ln.t_s - at) if ln.t_s >= at else ln for ln in lines]


class RebootingCan(FakeCan):
    """FakeCan whose tilt driver restarts at ``at_s`` (stamps from 0), or whose AMU stops at ``amu_off_s``."""

    def __init__(self, motor: MotorSim, at_s: float = 1e9, amu_off_s: float = 1e9,
                 lost_at_s: float = 1e9) -> None:
        super().__init__(motor)
        self.at_s, self.amu_off_s, self.lost_at_s = at_s, amu_off_s, lost_at_s
        self.bus = type("Bus", (), {"stats": {"port_losses": 0}})()

    def poll(self, timeout_s: float = 0.0) -> list:
        if self.motor.t_s >= self.lost_at_s:  # the adapter vanished: counted once, silent since
            self.bus.stats["port_losses"] = 1
            self.motor.advance(0.02)
            return []
        out = []
        for s in super().poll(timeout_s):
            if isinstance(s, AttitudeSample) and s.t_s >= self.amu_off_s:
                continue
            if isinstance(s, TiltSample) and s.t_s >= self.at_s:
                s = dataclasses.replace(s, t_s=s.t_s - self.at_s)
            out.append(s)
        return out


def _app(tmp_path, lrf, can, motor: MotorSim) -> OnboardApp:
    app = OnboardApp(_cfg(tmp_path), lrf, can)
    app.monotonic = lambda: START_S + motor.t_s
    app.started_s = START_S
    return app


def test_an_lrf_reboot_mid_run_ends_it_as_a_device_fault_naming_the_reboot(tmp_path):
    motor = MotorSim()
    app = _app(tmp_path, RebootingLrf(motor, at_s=3.0), FakeCan(motor), motor)
    summary = app.run()
    assert summary["stopped_by"] == "device" and not summary["plan_done"]
    failure = summary["device_failure"]
    assert failure.startswith("lrf rebooted: its clock restarted at onboard t=3.1"), failure  # the fake's lag
    assert summary["lines_rejected"][REJECT_REASON] >= 1
    assert summary["lines_out_of_order"] == 0, "no line across the reboot reached the timeline"
    assert all(t1 >= t0 for t0, t1 in summary["phases"].values())
    assert [f["kind"] for f in summary["faults"]] == ["rebooted"]
    assert 3.0 <= summary["faults"][0]["t_onboard_s"] <= 3.2


def test_a_tilt_driver_reboot_ends_the_run_before_its_time_reaches_the_controller(tmp_path):
    motor = MotorSim()
    app = _app(tmp_path, FakeLrf(motor), RebootingCan(motor, at_s=4.0), motor)
    summary = app.run()
    assert summary["stopped_by"] == "device"
    failure = summary["device_failure"]
    assert failure.startswith("tilt motor driver rebooted: its clock restarted at onboard t=4.0"), failure
    assert summary["samples_rejected"][REJECT_REASON] >= 1
    assert app.controller.t_known_s >= 3.98, "the controller's time never went back"


def _watched(app: OnboardApp) -> OnboardApp:
    """The watches rover-onboard installs, on the app's clock (the fakes' device time here)."""
    app.watches = device_watches(app.cfg, "slcan:test", app.monotonic)
    return app


def test_a_silent_amu_while_the_motors_report_is_a_device_fault_within_its_device_time_limit(tmp_path):
    motor = MotorSim()
    app = _watched(_app(tmp_path, FakeLrf(motor), RebootingCan(motor, amu_off_s=2.0), motor))
    app.cfg = dataclasses.replace(app.cfg, can=dataclasses.replace(app.cfg.can, silence_s=600.0))
    app.watches = device_watches(app.cfg, "slcan:test", app.monotonic)  # the bus's wall limit far away
    summary = app.run()
    limit = app.cfg.attitude.device_silence_s
    assert limit == 3.0
    assert summary["stopped_by"] == "device" and not summary["plan_done"]
    failure = summary["device_failure"]
    assert failure.startswith("amu: slcan:test: no attitude frames (0x041..0x043): silent for 3.0 s of "
                              "device time while the motor drivers report"), failure
    assert summary["stopped_in"]["t_s"] == pytest.approx(2.0 + limit, abs=0.05)  # the last AMU frame + limit
    kinds = {f["kind"]: f for f in summary["faults"]}
    assert kinds["amu_restarted"]["count"] >= 2, "the start re-sent once a second before the limit"
    silent = kinds["silent"]
    assert silent["device"] == "amu" and silent["count"] == 1
    assert silent["t_onboard_s"] == silent["last_onboard_s"] == pytest.approx(2.0 + limit, abs=0.05)
    assert all({"t_onboard_s", "last_onboard_s"} <= set(f) for f in summary["faults"])


def test_a_host_that_stalls_never_makes_the_amu_silent(tmp_path):
    motor = MotorSim()
    app = _watched(_app(tmp_path, FakeLrf(motor), FakeCan(motor), motor))
    wall = [0.0]
    app.monotonic = lambda: START_S + motor.t_s + wall[0]
    for _ in range(150):
        app.step() if app.controller.phase != "idle" else app.begin()
        wall[0] += 0.05  # each pass stalls the host 50 ms more than the devices' time: 7.5 s in all
        for w in app.watches:
            w.check()
    assert app.stopped_by == "plan"


def test_a_port_loss_before_the_watchdog_is_named_first_with_its_time(tmp_path):
    motor = MotorSim()
    app = _watched(_app(tmp_path, FakeLrf(motor), RebootingCan(motor, lost_at_s=2.5), motor))
    summary = app.run()
    failure = summary["device_failure"]
    assert failure.startswith("can: port lost at onboard t=2.5"), failure
    assert "; then can: slcan:test: no motor status frames: silent for" in failure
    t_lost = pytest.approx(2.5, abs=0.03)
    loss = {"kind": "port_lost", "device": "can", "t_onboard_s": t_lost, "last_onboard_s": t_lost, "count": 1,
            "data_back_at_onboard_s": None}
    t_silent = pytest.approx(2.5 + app.cfg.can.silence_s, abs=0.05)
    silent = {"kind": "silent", "device": "can", "t_onboard_s": t_silent, "last_onboard_s": t_silent,
              "count": 1}
    assert summary["faults"] == [loss, silent], "the AMU start is not re-sent to a bus that is away"


def test_a_port_that_came_back_with_data_is_not_the_cause_of_a_later_fault():
    t = [0.0]
    count = [0]
    log = FaultLog(lambda: t[0])
    log.watch("lrf", lambda: count[0])
    count[0], t[0] = 1, 5.0
    log.update([])
    t[0] = 6.0
    log.update(["lrf"])
    assert log.cause("can: silent") == "can: silent"
    assert log.losses[0].as_dict() == {"kind": "port_lost", "device": "lrf", "t_onboard_s": 5.0,
                                       "last_onboard_s": 5.0, "count": 1, "data_back_at_onboard_s": 6.0}
    assert port_losses(None) == 0 and port_losses(type("D", (), {"stats": {"port_losses": 2}})()) == 2
