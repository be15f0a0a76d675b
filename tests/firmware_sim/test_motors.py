"""The motor-driver emulators on the in-process CAN bus (simulated time)."""

from __future__ import annotations

import pytest

from estimator.errors import ConfigError
from estimator.protocols.motors import (
    DriverState,
    TiltCommand,
    TiltStatus,
    WheelCommand,
    WheelStatus,
    decode_motor,
    encode_motor,
)
from estimator.protocols.slcan import CanFrame
from firmware_sim.backends import ConstantAmu, IdealTilt, IdealWheels, ManualClock, ScriptedLrf
from firmware_sim.can.bus import CanBus
from firmware_sim.can.motors import TiltMotorDriver, WheelDriver, device_time_ms
from firmware_sim.devices import Backends, DeviceSet, DeviceSetConfig
from tests.firmware_sim.can_fault_rig import Recorder as BusRecorder


class Recorder(BusRecorder):
    """The rig's bus recorder, with the frames decoded by kind."""

    def messages(self, kind: type) -> list:
        out = []
        for frame, _ in self.frames:
            try:
                message = decode_motor(frame)
            except Exception:
                continue
            if isinstance(message, kind):
                out.append(message)
        return out


def run(bus: CanBus, clock: ManualClock, seconds: float, dt_s: float = 0.005) -> None:
    for _ in range(round(seconds / dt_s)):
        bus.tick(clock.advance(dt_s))


def test_tilt_command_moves_backend_and_status_reports_it():
    clock = ManualClock(0.0)
    bus = CanBus()
    tilt = IdealTilt(clock, angle_deg=90.0)
    driver = TiltMotorDriver(bus, tilt)
    rec = Recorder(bus)
    run(bus, clock, 0.1)
    first = rec.messages(TiltStatus)
    assert [s.t_ms for s in first] == [20, 40, 60, 80, 100]  # powered at the first tick (5 ms)
    assert all(s.angle_deg == 90.0 and s.state == DriverState.IDLE for s in first)
    bus.send(encode_motor(TiltCommand(target_deg=80.0, rate_limit_dps=7.0)), clock(), sender=rec)
    assert driver.commands == 1
    run(bus, clock, 1.0)
    last = rec.messages(TiltStatus)[-1]
    assert last.t_ms == 1100
    assert last.angle_deg == pytest.approx(90.0 - 7.0 * 1.0, abs=0.011)
    assert last.state == DriverState.MOVING
    run(bus, clock, 0.4)
    assert rec.messages(TiltStatus)[-1].angle_deg == pytest.approx(90.0 - 7.0 * 1.4, abs=0.011)
    run(bus, clock, 0.1)  # 10 deg at 7 deg/s: there after 1.43 s
    assert rec.messages(TiltStatus)[-1].angle_deg == 80.0
    assert rec.messages(TiltStatus)[-1].state == DriverState.HOLDING


def test_wheel_drivers_follow_their_own_command_only():
    clock = ManualClock(0.0)
    bus = CanBus()
    wheels = IdealWheels(clock, counts_per_m=10000.0)
    drivers = [WheelDriver(bus, wheels, i) for i in range(4)]
    rec = Recorder(bus)
    bus.send(encode_motor(WheelCommand(wheel=1, speed_rad_s=2.0)), 0.0, sender=rec)
    assert [d.commands for d in drivers] == [0, 1, 0, 0]
    assert wheels.speed(1) == pytest.approx(2.0 * 0.091)
    run(bus, clock, 1.0)
    statuses = rec.messages(WheelStatus)
    assert len(statuses) == 4 * 50  # 0.02 .. 1.0 (powered at the first tick, 5 ms)
    at_1s = {s.wheel: s for s in statuses if s.t_ms == 1000}
    assert at_1s[0].counts == 0 and at_1s[0].state == DriverState.IDLE
    assert at_1s[1].counts == pytest.approx(0.182 * 10000, abs=1)
    assert at_1s[1].state == DriverState.MOVING


def test_late_ticks_send_every_status_at_its_own_time():
    clock = ManualClock(0.0)
    bus = CanBus()
    driver = TiltMotorDriver(bus, IdealTilt(clock))
    rec = Recorder(bus)
    for _ in range(3):
        bus.tick(clock.advance(0.1))
    assert [s.t_ms for s in rec.messages(TiltStatus)] == list(range(100, 301, 20))
    assert [round(t, 3) for _, t in rec.frames] == [k / 1000 for k in range(100, 301, 20)]
    assert driver.frames_late == 8  # 120..180 and 220..280 left 0.02 s or more after their time


def test_device_time_wraps_at_24_bits():
    assert device_time_ms(16777.215) == 16777215
    assert device_time_ms(16777.216) == 0
    assert device_time_ms(16777.300) == 84


def test_bad_config_is_refused():
    clock = ManualClock(0.0)
    with pytest.raises(ConfigError, match="wheel=4"):
        WheelDriver(CanBus(), IdealWheels(clock), 4)
    with pytest.raises(ConfigError, match="period_s"):
        TiltMotorDriver(CanBus(), IdealTilt(clock), period_s=0.0)


def test_bad_command_frame_counted_not_applied():
    clock = ManualClock(0.0)
    bus = CanBus()
    tilt = IdealTilt(clock, angle_deg=45.0)
    driver = TiltMotorDriver(bus, tilt)
    bus.send(CanFrame(0x100, b"\x01\x02"), 0.0)  # TiltCommand needs 4 bytes
    assert driver.bad_commands == 1 and driver.commands == 0
    run(bus, clock, 1.0)
    assert tilt.angle_deg() == 45.0


def test_device_set_puts_motor_statuses_before_amu_frames(tmp_path):
    clock = ManualClock(0.0)
    backends = Backends(ScriptedLrf(clock), ConstantAmu(clock), tilt=IdealTilt(clock),
                        wheels=IdealWheels(clock))
    dev = DeviceSet(tmp_path, backends, DeviceSetConfig(lrf_tcp_port=0))
    assert len(dev.motors.drivers) == 5
    rec = Recorder(dev.bus)
    dev.bus.send(CanFrame(0x050, b"\x01\x01"), 0.0)
    for _ in range(10):
        dev.tick(clock.advance(0.02))
    ids = [frame.arbitration_id for frame, _ in rec.frames if frame.arbitration_id != 0x050]
    # the cycle of t=0 (before the first status), then at 0.02 the statuses first, then the cycle
    assert ids[:11] == [0x041, 0x042, 0x043, 0x101, 0x120, 0x121, 0x122, 0x123, 0x041, 0x042, 0x043]
    assert ids.count(0x101) == 10


def test_late_tick_keeps_statuses_and_amu_frames_in_time_order(tmp_path):
    clock = ManualClock(0.0)
    backends = Backends(ScriptedLrf(clock), ConstantAmu(clock), tilt=IdealTilt(clock))
    dev = DeviceSet(tmp_path, backends, DeviceSetConfig(lrf_tcp_port=0))
    rec = Recorder(dev.bus)
    dev.tick(clock.advance(0.013))
    dev.bus.send(CanFrame(0x050, b"\x01\x01"), 0.013)  # AMU cycles on its clock: 0.02 k from 0.02
    dev.tick(clock.advance(0.002))
    dev.tick(clock.advance(0.1))  # one late tick (0.115): 5 cycles and 5 statuses due
    kinds = [(round(t, 3), "S" if f.arbitration_id == 0x101 else "A") for f, t in rec.frames
             if f.arbitration_id in (0x101, 0x041)]
    assert kinds == [(0.02, "S"), (0.02, "A"), (0.04, "S"), (0.04, "A"), (0.06, "S"), (0.06, "A"),
                     (0.08, "S"), (0.08, "A"), (0.1, "S"), (0.1, "A")]  # each at its time, statuses first
