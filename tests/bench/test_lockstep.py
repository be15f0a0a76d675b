"""One seed, one verdict in HIL: commands act at the tick after the status they answer, the world waits.

The tilt motor turns at a command's own time between physics steps; the motor drivers apply a command
at the control tick after the latest status they sent; direct mode's routing does the same with the
latest status polled; the reply gate holds the world at power-on and for a reply its plan predicts,
and gives up after its wall wait (fake wall clocks: nothing here waits on the host).
"""

from __future__ import annotations

import threading
from types import SimpleNamespace

import pytest

from bench.hil.backends import BenchLrf
from bench.hil.lockstep import STATUS_PERIOD_S, ReplyGate
from bench.hil.pacing import PaceConfig, PacedLoop
from bench.rover.tilt_motor import TiltMotor
from bench.world import World, WorldConfig
from estimator.onboard.config import PlanConfig
from estimator.protocols.motors import TiltCommand, TiltStatus, WheelCommand, encode_motor
from estimator.protocols.samples import TiltSample
from firmware_sim.backends import IdealWheels, ManualClock
from firmware_sim.can.bus import CanBus
from firmware_sim.can.motors import TiltMotorDriver, WheelDriver
from scenarios.runners.in_process import InProcessCan
from scenarios.runners.reply_shadow import ReplyShadow


class FakeWall:
    """A wall clock that sleep() advances."""

    def __init__(self) -> None:
        self.t = 50.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


class TimedTilt:
    """A tilt backend that notes when each command is to act."""

    def __init__(self) -> None:
        self.at: list[tuple[float | None, float]] = []

    def command_at(self, t_s: float | None, target_deg: float, rate_deg_s: float) -> None:
        self.at.append((t_s, target_deg))

    def angle_deg(self) -> float:
        return 90.0


def test_tilt_motor_turns_at_the_commanded_time_between_steps():
    motor = TiltMotor()
    motor.start(0.0)
    motor.advance(0.0125)  # mid-tick, as after a physics step
    motor.command_at(0.02, 50.0, 7.0)
    assert motor.pending and motor.tilt_at(0.0125) == 90.0
    motor.advance(0.0375)
    assert motor.tilt_at(0.02) == pytest.approx(90.0)
    assert motor.tilt_at(0.0375) == pytest.approx(90.0 - 7.0 * 0.0175, abs=1e-9)
    assert not motor.pending


def test_a_command_for_a_passed_time_acts_at_once_and_an_immediate_one_drops_the_pending():
    motor = TiltMotor()
    motor.start(0.0)
    motor.advance(0.05)
    motor.command_at(0.02, 80.0, 7.0)  # its time has passed: from now
    motor.command_at(0.5, 20.0, 7.0)
    motor.command(60.0, 7.0)
    assert not motor.pending
    motor.advance(1.0)
    assert motor.tilt_at(1.0) == pytest.approx(90.0 - 7.0 * 0.95, abs=1e-9)


def test_a_command_arriving_mid_tick_acts_at_the_tick_after_the_latest_status():
    clock, bus = ManualClock(0.0), CanBus()
    tilt = TimedTilt()
    TiltMotorDriver(bus, tilt)
    bus.send(encode_motor(TiltCommand(70.0)), clock(), sender=None)  # before the first status: at once
    for _ in range(9):  # statuses at 0.00 ... 0.04; the bus at 0.045
        bus.tick(clock.advance(0.005) - 0.005)
    bus.send(encode_motor(TiltCommand(60.0)), 0.047, sender=None)
    assert tilt.at == [(None, 70.0), (pytest.approx(0.06), 60.0)]


def test_wheel_commands_act_at_the_same_tick():
    clock, bus = ManualClock(0.0), CanBus()
    wheels = IdealWheels(clock)
    noted: list[tuple[int, float | None, float]] = []
    wheels.set_speed_at = lambda wheel, t_s, m_s: noted.append((wheel, t_s, m_s))  # type: ignore[attr-defined]
    WheelDriver(bus, wheels, 0)
    bus.tick(0.013)  # the first status: 0.02 is not yet due, the driver powered at 0.013
    bus.tick(0.021)
    bus.send(encode_motor(WheelCommand(0, 2.0)), 0.033, sender=None)
    assert noted == [(0, pytest.approx(0.04), pytest.approx(2.0 * 0.091))]


def test_direct_routing_acts_at_the_tick_after_the_latest_status_polled():
    class Tilt:
        def __init__(self) -> None:
            self.at: list = []

        def command_at(self, t_s, target, rate):
            self.at.append((t_s, target))

    class Wheels:
        def __init__(self) -> None:
            self.at: list = []

        def set_speed_at(self, wheel, t_s, m_s):
            self.at.append((wheel, t_s))

    tilt, wheels = Tilt(), Wheels()
    can = InProcessCan(tilt, wheels, ("FL", "FR"))  # type: ignore[arg-type]
    can.command_tilt(90.0, 7.0)  # the plan's first command, no status yet: at once
    can.feed(TiltSample(0.52, 1.0))
    can.poll()
    can.command_tilt(50.0, 7.0)
    can.command_wheels(0.02)
    assert tilt.at == [(None, 90.0), (pytest.approx(0.54), 50.0)]
    assert wheels.at == [(0, pytest.approx(0.54)), (1, pytest.approx(0.54))]


def status_frame(angle_deg: float, t_s: float):
    return encode_motor(TiltStatus(angle_deg, round(t_s * 1000)))


def test_gate_holds_at_power_on_until_the_first_tilt_command():
    wall = FakeWall()
    gate = ReplyGate(None, wall, power_on_wall_s=30.0)
    assert gate.hold_s() == 0.0
    gate.on_frame(encode_motor(WheelCommand(0, 0.0)), 0.0)  # the wheels first: still held
    assert gate.hold_s() == 0.0
    gate.on_frame(encode_motor(TiltCommand(90.0)), 0.0)
    assert gate.started and gate.hold_s() is None


def test_gate_power_on_wait_ends_after_its_wall_time():
    wall = FakeWall()
    gate = ReplyGate(None, wall, power_on_wall_s=30.0)
    wall.t += 31.0
    assert gate.hold_s() is None and gate.started and gate.timeouts == 1


def test_gate_holds_the_tick_after_a_status_whose_reply_is_due():
    wall = FakeWall()
    gate = ReplyGate(lambda status, t: 5 if status.angle_deg == 50.0 else 0, wall, wait_wall_s=2.0)
    gate.on_frame(encode_motor(TiltCommand(90.0)), 0.0)
    gate.on_frame(status_frame(49.0, 1.0), 1.0)
    assert gate.hold_s() is None
    gate.on_frame(status_frame(50.0, 1.02), 1.02)
    assert gate.hold_s() == pytest.approx(1.02 + STATUS_PERIOD_S)
    for wheel in range(4):
        gate.on_frame(encode_motor(WheelCommand(wheel, 1.0)), 1.02)
        assert gate.hold_s() == pytest.approx(1.04)
    gate.on_frame(encode_motor(TiltCommand(35.0)), 1.02)
    assert gate.hold_s() is None
    assert gate.report() == {"lockstep_waits": 1, "lockstep_timeouts": 0, "lockstep_unexpected_commands": 0}


def test_gate_stops_predicting_after_a_reply_that_never_came():
    wall = FakeWall()
    gate = ReplyGate(lambda status, t: 1, wall, wait_wall_s=2.0)
    gate.on_frame(encode_motor(TiltCommand(90.0)), 0.0)
    gate.on_frame(status_frame(50.0, 1.0), 1.0)
    wall.t += 2.5
    assert gate.hold_s() is None and gate.timeouts == 1
    gate.on_frame(status_frame(50.0, 1.02), 1.02)
    assert gate.hold_s() is None and gate.waits == 1


def test_shadow_answers_the_status_at_the_nod_end_with_one_tilt_frame():
    plan = PlanConfig(reference=False, moving="nod", start_deg=35.0, end_deg=50.0, rate_deg_s=7.0,
                      moving_s=30.0, settle_s=0.2, speed_m_s=0.02)
    shadow = ReplyShadow(plan, wheels=4)
    assert shadow(TiltStatus(35.0, 0), 0.0) == 4 + 1  # at the start: the drive and the sweep down
    assert shadow(TiltStatus(40.0, 700), 0.7) == 0
    assert shadow(TiltStatus(50.0, 2200), 2.2) == 1  # the nod turns back


class Devices:
    """A devices stand-in that notes the times it is ticked at."""

    def __init__(self) -> None:
        self.ticks: list[float] = []

    def tick(self, now_s: float) -> None:
        self.ticks.append(now_s)


@pytest.fixture(scope="module")
def world():
    w = World(WorldConfig(speed_m_s=0.0))
    yield w
    w.close()


def test_paced_loop_behind_its_pace_ticks_the_devices_at_each_status_boundary(world):
    wall, devices = FakeWall(), Devices()
    wall.sleep = lambda dt: setattr(wall, "t", wall.t + 0.1)  # a loaded host: 24 steps due per pass
    gate = SimpleNamespace(started=True, hold_s=lambda: None)
    lrf = BenchLrf(world, threading.RLock())
    loop = PacedLoop(world, lrf, devices, lrf.lock, wall, wall.sleep, PaceConfig(speed=1.0), gate)
    t0 = world.clock.t_s
    loop.run(lambda: False, timeout_wall_s=100.0, until_sim_s=t0 + 0.5)
    first = int(t0 / STATUS_PERIOD_S) + 1
    for k in range(first, int(world.clock.t_s / STATUS_PERIOD_S)):
        boundary = k * STATUS_PERIOD_S
        assert any(boundary - 1e-9 <= t < boundary + world.dt_s for t in devices.ticks), boundary


def test_paced_loop_steps_and_ticks_nothing_before_power_on(world):
    wall, devices = FakeWall(), Devices()
    gate = SimpleNamespace(started=False, hold_s=lambda: 0.0)
    lrf = BenchLrf(world, threading.RLock())
    loop = PacedLoop(world, lrf, devices, lrf.lock, wall, wall.sleep, PaceConfig(speed=1.0), gate)
    t0 = world.clock.t_s
    stats = loop.run(lambda: wall.t > 51.0, timeout_wall_s=100.0)
    assert stats.ended_by == "done" and stats.steps == 0 and world.clock.t_s == t0 and not devices.ticks


def test_paced_loop_holds_the_world_before_a_due_tick(world):
    wall, devices = FakeWall(), Devices()
    t0 = world.clock.t_s
    hold = (int(t0 / STATUS_PERIOD_S) + 3) * STATUS_PERIOD_S
    gate = SimpleNamespace(started=True, hold_s=lambda: hold)
    lrf = BenchLrf(world, threading.RLock())
    loop = PacedLoop(world, lrf, devices, lrf.lock, wall, wall.sleep, PaceConfig(speed=1.0), gate)
    stats = loop.run(lambda: wall.t > 60.0, timeout_wall_s=100.0, until_sim_s=t0 + 1.0)
    assert stats.ended_by == "done"
    assert hold - world.dt_s - 1e-9 <= world.clock.t_s < hold


def test_the_devices_are_first_ticked_at_the_held_time_once_the_plan_begins(world):
    wall, devices = FakeWall(), Devices()
    gate = ReplyGate(None, wall)
    lrf = BenchLrf(world, threading.RLock())
    loop = PacedLoop(world, lrf, devices, lrf.lock, wall, wall.sleep, PaceConfig(speed=1.0), gate)
    t0 = world.clock.t_s
    loop.run(lambda: wall.t > 50.5, timeout_wall_s=100.0)
    assert not devices.ticks and world.clock.t_s == t0
    gate.on_frame(encode_motor(TiltCommand(90.0)), 0.0)  # the onboard's first command
    loop.run(lambda: wall.t > 51.0, timeout_wall_s=100.0)
    assert devices.ticks[0] == t0 and world.clock.t_s > t0  # the drivers power on where the world stood


def test_gate_holds_at_power_on_until_the_onboards_other_devices_are_on():
    wall = FakeWall()
    streaming = [False]
    gate = ReplyGate(None, wall, power_on_wall_s=30.0, ready=lambda: streaming[0], ready_wall_s=5.0)
    gate.on_frame(encode_motor(TiltCommand(90.0)), 0.0)  # the CAN command before the LRF's stream is on
    assert gate.started and gate.hold_s() == 0.0
    wall.t += 4.0
    assert gate.hold_s() == 0.0
    streaming[0] = True
    assert gate.hold_s() is None and gate.timeouts == 0
    streaming[0] = False  # a stream that ends later holds nothing: power-on is over
    assert gate.hold_s() is None


def test_gate_readiness_wait_ends_after_its_wall_time():
    wall = FakeWall()
    gate = ReplyGate(None, wall, power_on_wall_s=30.0, ready=lambda: False, ready_wall_s=5.0)
    gate.on_frame(encode_motor(TiltCommand(90.0)), 0.0)
    assert gate.hold_s() == 0.0
    wall.t += 6.0
    assert gate.hold_s() is None and gate.timeouts == 1
