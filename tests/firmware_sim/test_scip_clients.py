"""Independent clients (hokuyolx over TCP, pyserial on the pty) against the SCIP emulator."""

from __future__ import annotations

import numpy as np
import pytest
import serial
from hokuyolx import HokuyoLX

from firmware_sim.backends import ScriptedLrf, ScriptedLrfConfig
from firmware_sim.scip.sensor import ScipSensor
from tests.devices import served_lrf


@pytest.fixture
def lrf_devices(wall_clock, tmp_path):
    """A noisy scripted LRF behind one sensor serving TCP (any free port) and a pty."""
    lrf = ScriptedLrf(wall_clock, ScriptedLrfConfig(noise_mm=7.0, seed=11))
    sensor = ScipSensor(lrf)
    with served_lrf(sensor, wall_clock, tmp_path) as (server, pty):
        yield lrf, sensor, server, pty


def test_hokuyolx_params_single_scan_and_stream(lrf_devices):
    lrf, sensor, server, _ = lrf_devices
    laser = HokuyoLX(addr=("127.0.0.1", server.port), tsync=False, convert_time=False, timeout=3)
    try:
        assert (laser.amin, laser.amax, laser.aforw, laser.ares) == (0, 760, 380, 1440)
        assert laser.model == "UXM-30LX-EW(Hokuyo Automatic Co.,Ltd.)"
        assert laser.scan_freq == 20
        assert sensor.laser_on
        t_ms, scan = laser.get_dist()
        expected = lrf.line_at(t_ms / 1000.0).ranges_mm
        assert len(scan) == 761
        assert np.array_equal(scan, expected)
        got = list(laser.iter_dist(scans=3))
        assert [pending for _, _, pending in got] == [2, 1, 0]
        stamps = [t for _, t, _ in got]
        assert np.diff(stamps).tolist() == [50, 50]
        for ranges, t, _ in got:
            assert np.array_equal(ranges, lrf.line_at(t / 1000.0).ranges_mm)
        assert not np.array_equal(got[0][0], got[1][0])  # the noise makes each line its own
        t_ms, part = laser.get_dist(start=100, end=200, grouping=4)
        full = lrf.line_at(t_ms / 1000.0).ranges_mm
        assert np.array_equal(part, [full[s:min(s + 4, 201)].min() for s in range(100, 201, 4)])
    finally:
        laser.close()


def test_second_tcp_client_served_after_first_leaves(lrf_devices):
    _, _, server, _ = lrf_devices
    for _ in range(2):
        laser = HokuyoLX(addr=("127.0.0.1", server.port), tsync=False, convert_time=False, timeout=3,
                         activate=False)
        assert laser.amax == 760
        laser.close()
    assert server.clients_served >= 1


def read_reply(port: serial.Serial, max_reads: int = 100) -> list[bytes]:
    """Lines of one reply (up to LF LF), read with plain pyserial."""
    data = b""
    for _ in range(max_reads):
        data += port.read(port.in_waiting or 1)
        if b"\n\n" in data:
            return data[: data.index(b"\n\n")].split(b"\n")
    raise AssertionError(f"no complete reply on the pty: {data!r}")


def test_pty_serves_pp_and_gd_by_stable_name(lrf_devices):
    lrf, _, _, pty = lrf_devices
    with serial.serial_for_url(pty.path, baudrate=115200, timeout=0.05) as port:
        port.write(b"PP\n")
        lines = read_reply(port)
        assert lines[:2] == [b"PP", b"00P"]
        assert b"AMAX:760;n" in lines and b"SCAN:1200;R" in lines
        port.write(b"GD0380038001\n")
        lines = read_reply(port)
        assert lines[:2] == [b"GD0380038001", b"10Q"]  # laser still off
        port.write(b"BM\nGD0380038001\n")
        assert read_reply(port)[:2] == [b"BM", b"00P"]
        echo, status, stamp, data = read_reply(port)
        assert (echo, status) == (b"GD0380038001", b"00P")
        t_ms = sum((c - 0x30) << (6 * (3 - i)) for i, c in enumerate(stamp[:4]))
        value = sum((c - 0x30) << (6 * (2 - i)) for i, c in enumerate(data[:3]))
        assert value == lrf.line_at(t_ms / 1000.0).ranges_mm[380]
