"""python-can's own slcan interface against the emulated adapter and the AMU on the bus."""

from __future__ import annotations

import math
import struct

import can
import pytest

from estimator.protocols.slcan import CanFrame
from firmware_sim.backends import ConstantAmu, ManualClock, ScriptedLrf
from firmware_sim.devices import Backends, DeviceSet, DeviceSetConfig
from firmware_sim.pacer import Pacer

ROLL, PITCH, YAW = math.radians(3.5), math.radians(-2.25), math.radians(30.0)


@pytest.fixture
def devices(wall_clock, tmp_path):
    """A whole DeviceSet on a free TCP port and two ptys, ticked at speed 1.0."""
    backends = Backends(lrf=ScriptedLrf(wall_clock), amu=ConstantAmu(wall_clock, ROLL, PITCH, YAW))
    dev = DeviceSet(tmp_path, backends, DeviceSetConfig(lrf_tcp_port=0))
    endpoints = dev.start()
    pacer = Pacer(dev.tick, wall_clock).start()
    yield dev, endpoints
    pacer.stop()
    dev.stop()


def test_endpoints_are_stable_names(devices, tmp_path):
    _, endpoints = devices
    assert endpoints["lrf_pty"] == str(tmp_path / "lrf.pty")
    assert endpoints["can_pty"] == str(tmp_path / "can.pty")
    assert endpoints["lrf_tcp"].startswith("socket://127.0.0.1:")
    assert (tmp_path / "can.pty").is_symlink()


def test_python_can_slcan_receives_amu_attitude(devices):
    dev, endpoints = devices
    bus = can.Bus(interface="slcan", channel=endpoints["can_pty"], bitrate=1000000, sleep_after_open=0)
    try:
        assert bus.recv(timeout=0.3) is None  # the AMU is silent before its start command
        bus.send(can.Message(arbitration_id=0x050, data=[1, 1], is_extended_id=False))
        got = {}
        for _ in range(200):
            msg = bus.recv(timeout=0.5)
            if msg is not None:
                got.setdefault(msg.arbitration_id, msg)
            if len(got) == 3:
                break
        assert set(got) == {0x041, 0x042, 0x043}
        roll, pitch, yaw = struct.unpack("<3h", got[0x041].data)
        assert (roll, pitch, yaw) == (round(3.5 * 128), round(-2.25 * 128), round(-30.0 * 128))
        assert struct.unpack("<3h", got[0x042].data) == (0, 0, 0)
        assert dev.adapter.bitrate == 1000000 and dev.adapter.is_open
        bus.send(can.Message(arbitration_id=0x050, data=[0, 0], is_extended_id=False))
        while bus.recv(timeout=0.1) is not None:
            pass
        assert bus.recv(timeout=0.2) is None
        assert not dev.amu.running
    finally:
        bus.shutdown()


def test_amu_cycles_follow_simulated_time(tmp_path):
    clock = ManualClock(0.0)
    backends = Backends(ScriptedLrf(clock), ConstantAmu(clock))
    dev = DeviceSet(tmp_path, backends, DeviceSetConfig(lrf_tcp_port=0))
    dev.adapter.bitrate, dev.adapter.is_open = 1000000, True
    sent = []
    dev.adapter.connect(sent.append)
    dev.bus.send(CanFrame(0x050, b"\x01\x01"), 0.0)
    for _ in range(100):
        dev.tick(clock.advance(0.01))
    assert dev.amu.cycles == 51  # t = 0, 0.02, ..., 1.0
    assert sum(line.startswith(b"t041") for line in sent) == 51
