"""CanDevices over python-can: the real slcan interface on the emulated adapter's pty, and crafted frames."""

from __future__ import annotations

import math
import struct
import time

import can
import numpy as np
import pytest

from estimator.drivers.can_devices import CanBusConfig, CanDevices, open_can_bus
from estimator.errors import ConfigError, PortError
from estimator.protocols.motors import TiltStatus, WheelStatus, encode_motor
from estimator.protocols.samples import AttitudeSample, TiltSample, WheelSample
from firmware_sim.backends import ConstantAmu, IdealTilt, IdealWheels, ScriptedLrf
from firmware_sim.devices import Backends, DeviceSet, DeviceSetConfig
from firmware_sim.pacer import Pacer
from tests.clocks import WallClock

ROLL, PITCH, YAW = math.radians(3.5), math.radians(-2.25), math.radians(30.0)
QUANTUM_RAD = math.radians(1 / 128)


class HeldClock:
    """Simulated time that moves only when the pacer ticks (as the bench's clock moves with the world)."""

    def __init__(self, wall: WallClock) -> None:
        self.wall = wall
        self.t_s = wall()

    def __call__(self) -> float:
        return self.t_s

    def step(self, tick):
        def stepped(now_s: float) -> None:
            self.t_s = now_s
            tick(now_s)
        return stepped


@pytest.fixture
def rover(tmp_path):
    """A DeviceSet with AMU, tilt and wheels, ticked at speed 1.0, and CanDevices on python-can's slcan."""
    clock = HeldClock(WallClock(5.0))
    backends = Backends(lrf=ScriptedLrf(clock), amu=ConstantAmu(clock, ROLL, PITCH, YAW),
                        tilt=IdealTilt(clock, angle_deg=90.0),
                        wheels=IdealWheels(clock, counts_per_m=10000.0))
    dev = DeviceSet(tmp_path, backends, DeviceSetConfig(lrf_tcp_port=0, lrf_pty=False))
    endpoints = dev.start()
    pacer = Pacer(clock.step(dev.tick), clock.wall).start()
    bus = None
    try:
        bus = open_can_bus(CanBusConfig("slcan", endpoints["can_pty"], extra={"sleep_after_open": 0}))
        yield CanDevices(bus), backends, clock
    finally:
        if bus is not None:
            bus.shutdown()
        pacer.stop()
        dev.stop()


def collect(devices: CanDevices, seconds: float) -> list:
    out = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        out += devices.poll(timeout_s=0.05)
    return out


def of(samples, kind):
    return [s for s in samples if isinstance(s, kind)]


def test_amu_samples_carry_attitude_and_bus_time(rover):
    devices, _, clock = rover
    assert of(collect(devices, 0.2), AttitudeSample) == []  # silent before the start command
    devices.start_amu()
    samples = collect(devices, 0.6)
    attitude = of(samples, AttitudeSample)
    assert len(attitude) >= 15
    for a in attitude:
        assert abs(a.roll_rad - ROLL) <= QUANTUM_RAD and abs(a.pitch_rad - PITCH) <= QUANTUM_RAD
        assert abs(a.yaw_rad - YAW) <= QUANTUM_RAD
    stamps = np.array([a.t_s for a in attitude])
    steps = np.diff(stamps)
    assert steps.min() > 0 and abs(np.median(steps) - 0.02) < 0.002  # 20 ms apart, up to tick latency
    assert stamps[0] > 5.0 and stamps[-1] <= clock() + 1e-6
    assert devices.stats.amu_before_bus_time == 0 and devices.stats.incomplete_amu == 0
    tilt_times = {s.t_s for s in of(samples, TiltSample)}
    assert len(tilt_times & set(stamps.round(6))) >= len(attitude) // 2  # stamped from the status times
    devices.stop_amu()


def test_tilt_command_moves_backend_and_comes_back(rover):
    devices, backends, _ = rover
    first = of(collect(devices, 0.15), TiltSample)
    assert first and all(math.isclose(s.tilt_rad, math.radians(90.0)) for s in first)
    devices.command_tilt(86.0, 20.0)  # 4 deg at 20 deg/s: there in 0.2 s
    moved = of(collect(devices, 0.5), TiltSample)
    assert backends.tilt.angle_deg() == 86.0
    assert math.isclose(moved[-1].tilt_rad, math.radians(86.0))
    middle = [math.degrees(s.tilt_rad) for s in moved if 86.0 < math.degrees(s.tilt_rad) < 90.0]
    assert middle and np.all(np.diff(middle) < 0)
    steps = np.diff([s.t_s for s in moved])  # measured at the first tick past each 20 ms boundary
    assert steps.min() > 0 and abs(np.median(steps) - 0.02) < 0.002


def test_wheel_commands_and_encoder_counts(rover):
    devices, backends, _ = rover
    devices.command_wheels(0.1)
    samples = of(collect(devices, 0.6), WheelSample)
    for i in range(4):
        assert backends.wheels.speed(i) == pytest.approx(round(0.1 / 0.091, 3) * 0.091)
    moving = [s for s in samples if s.counts[0] > 0]
    assert len(moving) >= 10 and all(None not in s.counts for s in samples)
    t = np.array([s.t_s for s in moving])
    counts = np.array([s.counts[0] for s in moving])
    slope = np.polyfit(t, counts, 1)[0]
    assert slope == pytest.approx(0.1 * 10000, rel=0.01)  # counts per second at 0.1 m/s
    assert devices.stats.incomplete_wheel_sets == 0


# --- crafted frames on python-can's virtual bus ----------------------------------------------------
@pytest.fixture
def virtual():
    """A CanDevices on a virtual channel and a second bus to inject frames."""
    channel = f"h10-{time.monotonic_ns()}"
    cfg = CanBusConfig("virtual", channel)
    bus, injector = open_can_bus(cfg), open_can_bus(cfg)
    yield CanDevices(bus, wheels=("FL", "RR")), injector
    bus.shutdown()
    injector.shutdown()


def send(bus, ident: int, data: bytes) -> None:
    bus.send(can.Message(arbitration_id=ident, data=data, is_extended_id=False))


def amu_cycle(bus) -> None:
    send(bus, 0x041, struct.pack("<3h", 128, -256, 0))
    send(bus, 0x042, struct.pack("<3h", 0, 0, 64))
    send(bus, 0x043, struct.pack("<3h", 0, 0, 8192))


def tilt_status(bus, t_ms: int, angle_deg: float = 45.0) -> None:
    frame = encode_motor(TiltStatus(angle_deg=angle_deg, t_ms=t_ms))
    send(bus, frame.arbitration_id, frame.data)


def test_amu_stamped_from_latest_status_plus_period(virtual):
    devices, inj = virtual
    tilt_status(inj, 1000)
    amu_cycle(inj)
    amu_cycle(inj)
    tilt_status(inj, 1040)
    amu_cycle(inj)
    samples = devices.poll(timeout_s=0.5)
    while len(samples) < 5:
        samples += devices.poll(timeout_s=0.5)
    att = of(samples, AttitudeSample)
    assert [a.t_s for a in att] == [1.0, 1.02, 1.04]
    assert att[0].roll_rad == pytest.approx(math.radians(1.0)) and att[0].pitch_rad == pytest.approx(
        math.radians(-2.0))
    assert att[0].yaw_rate == pytest.approx(-math.radians(1.0))
    assert [s.t_s for s in of(samples, TiltSample)] == [1.0, 1.04]


def test_incomplete_bad_and_unknown_frames_dropped(virtual):
    devices, inj = virtual
    tilt_status(inj, 500)
    send(inj, 0x041, struct.pack("<3h", 1, 2, 3))
    send(inj, 0x043, struct.pack("<3h", 1, 2, 3))  # 0x042 missing
    send(inj, 0x041, b"\x01\x02\x03\x04\x05")  # 5 bytes
    send(inj, 0x7FF, b"\x00")
    send(inj, 0x101, b"\x00")  # TiltStatus needs 8 bytes
    amu_cycle(inj)
    samples = []
    for _ in range(20):
        samples += devices.poll(timeout_s=0.05)
    assert [type(s) for s in samples] == [TiltSample, AttitudeSample]
    s = devices.stats
    assert (s.incomplete_amu, s.bad_frames, s.unknown_ids) == (1, 2, 1)


def test_wheel_sets_and_wrap_of_device_time(virtual):
    devices, inj = virtual
    for t_ms, wheels in (((1 << 24) - 10, (0, 3)), (10, (0,)), (30, (3, 0))):
        for w in wheels:
            frame = encode_motor(WheelStatus(wheel=w, counts=100 * w + t_ms % 1000, t_ms=t_ms))
            send(inj, frame.arbitration_id, frame.data)
    frame = encode_motor(WheelStatus(wheel=1, counts=7, t_ms=30))  # FR is not configured
    send(inj, frame.arbitration_id, frame.data)
    samples = []
    for _ in range(20):
        samples += devices.poll(timeout_s=0.05)
    assert [(s.t_s, s.counts) for s in samples] == [
        (16777.206, (206, None, None, 506)), (16777.226, (10, None, None, None)),
        (16777.246, (30, None, None, 330))]
    assert devices.stats.incomplete_wheel_sets == 1


def test_unopenable_bus_names_device_and_channel():
    with pytest.raises(PortError, match=r"can: .*slcan:/nonexistent/can\.pty"):
        open_can_bus(CanBusConfig("slcan", "/nonexistent/can.pty", extra={"sleep_after_open": 0}))


def test_bad_configs_refused():
    with pytest.raises(ConfigError, match=r"CanBusConfig: interface: 'slcann' is not a valid choice; "
                                          r"allowed: .*'slcan', 'socketcan'.*'virtual'"):
        CanBusConfig("slcann", "x")
    with pytest.raises(ConfigError, match=r"CanBusConfig: bitrate: 5 is out of range; allowed 10000 <="):
        CanBusConfig("virtual", "x", bitrate=5)
    with pytest.raises(ConfigError, match=r"CanDevices: wheels: \('middle_left',\) is not allowed; .*FL"):
        CanDevices(None, wheels=("middle_left",))


def test_vanished_adapter_is_reopened_and_the_amu_restarted(tmp_path):
    """The adapter's pty goes away and comes back under the same name: losses counted, samples resume."""
    from estimator.drivers.can_reconnect import ReconnectingBus

    clock = HeldClock(WallClock(5.0))

    def device_set() -> tuple[DeviceSet, Pacer, str]:
        backends = Backends(lrf=ScriptedLrf(clock), amu=ConstantAmu(clock, ROLL, PITCH, YAW),
                            tilt=IdealTilt(clock, angle_deg=90.0),
                            wheels=IdealWheels(clock, counts_per_m=10000.0))
        dev = DeviceSet(tmp_path, backends, DeviceSetConfig(lrf_tcp_port=0, lrf_pty=False))
        channel = dev.start()["can_pty"]
        return dev, Pacer(clock.step(dev.tick), clock.wall).start(), channel

    dev, pacer, channel = device_set()
    cfg = CanBusConfig("slcan", channel, extra={"sleep_after_open": 0})
    bus = ReconnectingBus(cfg, backoff_s=(0.05, 0.2))
    try:
        devices = CanDevices(bus)
        devices.start_amu()
        assert of(collect(devices, 0.5), AttitudeSample)
        pacer.stop()
        dev.stop()
        assert collect(devices, 0.5) == [] and bus.stats["port_losses"] == 1 and not bus.connected
        dev, pacer, again = device_set()
        assert again == channel  # the stable name the config points at
        back = of(collect(devices, 1.5), AttitudeSample)
        assert back, bus.stats
        assert bus.generation >= 1 and bus.stats["reconnects"] >= 1
        assert abs(back[-1].roll_rad - ROLL) < QUANTUM_RAD
    finally:
        bus.shutdown()
        pacer.stop()
        dev.stop()


def test_amu_cycles_after_a_reopen_wait_for_a_new_status(virtual):
    devices, inj = virtual
    tilt_status(inj, 1000)
    amu_cycle(inj)
    samples = devices.poll(timeout_s=0.5)
    while len(samples) < 2:
        samples += devices.poll(timeout_s=0.5)
    devices.bus.generation = 1  # as ReconnectingBus counts a reopening
    amu_cycle(inj)               # the AMU speaks first on the reopened bus: no bus time after the gap yet
    tilt_status(inj, 5000)
    amu_cycle(inj)
    later = devices.poll(timeout_s=0.5)
    while len(later) < 2:
        later += devices.poll(timeout_s=0.5)
    assert [a.t_s for a in of(later, AttitudeSample)] == [5.0], "never stamped at the time before the gap"
    assert devices.stats.amu_after_reopen == 1


def test_a_poll_reads_on_past_acknowledgements_and_status_replies(tmp_path):
    """python-can's recv(timeout=0) returns None for a line that is no frame (``z``, an ``F`` reply): the
    poll goes on while the port holds bytes, so one such line no longer ends it with frames waiting."""
    import os
    import pty

    from estimator.drivers.can_reconnect import ReconnectingBus
    from estimator.drivers.transport import buffered_channel

    master, slave = pty.openpty()
    bus = ReconnectingBus(CanBusConfig("slcan", buffered_channel(os.ttyname(slave)),
                                       extra={"sleep_after_open": 0}))
    try:
        stream = b"t1231AA\rz\rF24\r\rt1231BB\rt1231CC\r"
        os.write(master, stream)
        deadline = time.monotonic() + 30.0
        while bus.port.in_waiting < len(stream) and time.monotonic() < deadline:
            time.sleep(0.01)
        devices = CanDevices(bus)
        devices.poll(timeout_s=0.0)
        assert devices.stats.frames == 3, "every frame waiting is read in one poll"
        assert bus.port.status_replies.take() == [0x24]
    finally:
        bus.shutdown()
        os.close(master)
        os.close(slave)


def test_a_poll_at_its_bound_leaves_the_rest_to_the_next_poll_and_loses_none(monkeypatch):
    """A poll stops at MAX_FRAMES_PER_POLL frames; the frame it would fetch next waits for the next poll
    (it fetched one more and dropped it: a replay lost an AMU rates frame and stamped the cycle after
    20 ms early)."""
    from collections import deque

    import estimator.drivers.can_devices as cd

    class ListBus:
        def __init__(self, messages):
            self.messages = deque(messages)

        def recv(self, timeout=None):
            return self.messages.popleft() if self.messages else None

        def send(self, msg):
            pass

    monkeypatch.setattr(cd, "MAX_FRAMES_PER_POLL", 5)
    frames = [encode_motor(TiltStatus(angle_deg=40.0, t_ms=10 * k)) for k in range(12)]
    bus = ListBus([can.Message(arbitration_id=f.arbitration_id, data=f.data, is_extended_id=False)
                   for f in frames])
    devices = CanDevices(bus)
    polls = [devices.poll(timeout_s=0.0) for _ in range(4)]
    assert [len(p) for p in polls] == [5, 5, 2, 0]
    assert [s.t_s for p in polls for s in p] == pytest.approx([0.01 * k for k in range(12)])
