"""Periodic CAN frames keep their 20 ms device-time period whatever the tick rate (issue 19)."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest

from estimator.protocols.amu import decode_text_line
from estimator.protocols.motors import TiltCommand, encode_motor
from estimator.protocols.samples import AttitudeSample
from firmware_sim.amu_text import AmuTextDevice
from firmware_sim.backends import IdealTilt, ManualClock
from firmware_sim.can.bus import CanBus
from firmware_sim.can.motors import TiltMotorDriver
from tests.firmware_sim.can_fault_rig import CanRig, Recorder, tilt_statuses

PERIOD_S = 0.02


def irregular_steps(seconds: float, seed: int = 0) -> list[float]:
    """Tick steps of 1 to 40 ms (uniform, seeded) adding up to ``seconds``."""
    rng = np.random.default_rng(seed)
    steps, total = [], 0.0
    while total < seconds:
        step = round(float(rng.uniform(0.001, 0.040)), 6)
        steps.append(step)
        total += step
    return steps


class TickedRecorder:
    """Every frame with its bus time and the tick that carried it."""

    def __init__(self, rig: CanRig) -> None:
        self.rig = rig
        self.frames: list[tuple[int, float, float]] = []
        rig.bus.attach(self)

    def on_frame(self, frame, now_s):
        self.frames.append((frame.arbitration_id, now_s, self.rig.clock()))

    def tick(self, now_s):
        pass


def run_irregular(rig: CanRig, seconds: float, seed: int) -> None:
    for step in irregular_steps(seconds, seed):
        now = rig.clock.t_s = round(rig.clock() + step, 9)
        rig.plan.tick(now)
        rig.bus.tick(now)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_periodic_frame_is_20ms_after_the_last_of_its_stream(seed):
    rig = CanRig(timestamps=True)
    rec = TickedRecorder(rig)
    rig.host_sends(encode_motor(TiltCommand(20.0, 7.0)))
    rig.start_amu()
    run_irregular(rig, 20.0, seed)
    streams: dict[int, list[float]] = defaultdict(list)
    for ident, t, _ in rec.frames:
        if ident not in (0x050, 0x100):  # the host's commands
            streams[ident].append(t)
    assert set(streams) == {0x041, 0x042, 0x043, 0x101, 0x120, 0x121, 0x122, 0x123}
    for ident, times in streams.items():
        gaps = np.diff(times)
        assert np.allclose(gaps, PERIOD_S, rtol=0, atol=1e-9), hex(ident)
        assert len(times) >= 995
    bus_times = [t for _, t, _ in rec.frames]
    assert bus_times == sorted(bus_times)  # one time line across the devices
    statuses = tilt_statuses(rig.host.frames())
    assert set(np.diff([s.t_ms for s in statuses])) == {20}  # the DeviceTime signal too
    stamps = [int(line[-5:-1], 16) for line in rig.host.lines if line.startswith(b"t041")]
    assert set(np.diff(stamps) % 60000) == {20}  # and the adapter's timestamps
    late = sum(1 for ident, t, tick in rec.frames if ident == 0x101 and tick - t >= PERIOD_S - 1e-9)
    assert rig.motors.drivers[0].frames_late == late > 0  # 40 ms steps: some leave a period late
    amu_late = sum(1 for ident, t, tick in rec.frames if ident == 0x041 and tick - t >= PERIOD_S - 1e-9)
    assert rig.amu.frames_late == 3 * amu_late


def test_a_status_and_an_amu_cycle_of_the_same_time_go_status_first():
    rig = CanRig()
    rec = TickedRecorder(rig)
    rig.run_to(0.1)
    rig.start_amu()  # at 0.1: its cycles fall on the statuses' boundaries
    rig.clock.t_s = 0.5
    rig.bus.tick(0.5)  # one late tick
    order = [ident for ident, t, _ in rec.frames if t == pytest.approx(0.2)]
    assert order == [0x101, 0x120, 0x121, 0x122, 0x123, 0x041, 0x042, 0x043]


class HistoryTilt(IdealTilt):
    """A tilt backend that knows its recent angles (as the bench's does)."""

    def angle_deg_at(self, t_s: float) -> float:
        return 90.0 - 7.0 * t_s


def test_a_late_status_carries_the_value_measured_at_its_own_time():
    clock = ManualClock(0.0)
    bus = CanBus()
    TiltMotorDriver(bus, HistoryTilt(clock))
    got = Recorder(bus)
    bus.tick(0.0)
    bus.tick(clock.advance(0.1))
    assert [(s.t_ms, s.angle_deg) for s in tilt_statuses([f for f, _ in got.frames])] == [
        (k, round(90.0 - 7.0 * k / 1000, 2)) for k in range(0, 101, 20)]


class RollClock:
    """AMU backend whose roll in degrees is its sample time (the line shows when it was sampled)."""

    def __init__(self, clock: ManualClock) -> None:
        self.clock = clock

    def now_s(self) -> float:
        return self.clock()

    def attitude_at(self, t_s: float) -> AttitudeSample:
        return AttitudeSample(t_s, math.radians(t_s), 0.0, 0.0)


def test_amu_text_lines_are_sampled_at_their_own_cycle_times():
    clock = ManualClock(0.0)
    dev = AmuTextDevice(RollClock(clock))
    lines: list[bytes] = []
    dev.connect(lines.append)
    dev.feed(b"t05020707\r")
    for step in irregular_steps(5.0, seed=4):
        dev.tick(clock.advance(step))
    rolls = [decode_text_line(line).roll_deg for line in lines]
    assert np.allclose(np.diff(rolls), PERIOD_S, atol=1e-3)
    assert dev.lines_late > 0 and dev.lines_sent == len(lines) >= 249
