"""`rover-bench devices` is live from power-on, as real devices are: driven by independent clients
(hokuyolx over TCP, python-can's slcan client on the CAN pty, plain pyserial on the AMU text pty),
with no tilt or wheel command ever sent."""

from __future__ import annotations

import time
from pathlib import Path

import can
import numpy as np
import pytest
import serial
from hokuyolx import HokuyoLX
from hokuyolx.exceptions import HokuyoChecksumMismatch

from estimator.errors import ProtocolError
from estimator.protocols.amu import decode_amu, decode_text_line
from estimator.protocols.motors import TiltStatus, decode_motor
from estimator.protocols.slcan import CanFrame
from tests import processes

pytestmark = pytest.mark.paced

AMU_IDS = (0x041, 0x042, 0x043)


@pytest.fixture(scope="module")
def live_devices():
    """``rover-bench devices --scenario ramp_pitch`` as a child process; stopped by its own pid."""
    with processes.devices("--scenario", "ramp_pitch") as (proc, endpoints):
        yield proc, endpoints, time.monotonic()


def test_endpoints_name_every_port(live_devices):
    _, endpoints, _ = live_devices
    assert {"lrf_tcp", "lrf_pty", "can_pty", "amu_pty"} <= set(endpoints)
    for name in ("lrf_pty", "can_pty", "amu_pty"):
        assert Path(endpoints[name]).exists(), name


def _hokuyolx_session(host: str, port: int) -> tuple[int, list, float]:
    """One hokuyolx session: GD, then a 5-scan MD stream; (GD stamp, the scans, when GD answered)."""
    laser = HokuyoLX(addr=(host, port), tsync=False, convert_time=False, timeout=3)
    try:
        t_ms, scan = laser.get_dist()
        answered = time.monotonic()
        assert len(scan) == 761  # the tilt holds at 90 deg (horizontal): mostly no echo, and that is right
        return t_ms, list(laser.iter_dist(scans=5)), answered
    finally:
        laser.close()


def test_hokuyolx_gets_a_scan_and_a_stream_without_any_tilt_command(live_devices):
    _, endpoints, t_up = live_devices
    host, port = endpoints["lrf_tcp"].removeprefix("socket://").split(":")
    for attempt in range(3):
        try:
            t_ms, got, answered = _hokuyolx_session(host, int(port))
            break
        except HokuyoChecksumMismatch:
            # hokuyolx reads until a chunk *ends* in LF LF: when the machine is so loaded that two
            # replies reach it in one read, it sees one reply with an empty line and fails (SCIP.md:
            # "two scans arriving in one read"). A real sensor does the same to it; a new session
            # is what its user does. The bytes themselves are checked by the emulator's own tests.
            assert attempt < 2, "hokuyolx failed three sessions in a row"
    stamps = [t for _, t, _ in got]
    assert len(got) == 5 and [p for _, _, p in got] == [4, 3, 2, 1, 0]
    assert (np.diff(stamps) > 0).all(), stamps
    assert stamps[0] > t_ms
    first_scan_s = answered - t_up
    assert first_scan_s < 5.0, f"first GD answered {first_scan_s:.2f} s after the endpoints line"


def _tilt_time_s(msg: can.Message) -> float | None:
    """The device time of a tilt status frame (motors.dbc), else None."""
    try:
        message = decode_motor(CanFrame(msg.arbitration_id, bytes(msg.data)))
    except ProtocolError:
        return None
    return message.t_ms / 1000.0 if isinstance(message, TiltStatus) else None


def test_slcan_client_gets_amu_frames_after_the_start_command_only(live_devices):
    _, endpoints, _ = live_devices
    bus = can.Bus(interface="slcan", channel=endpoints["can_pty"], bitrate=1_000_000, sleep_after_open=0)
    try:
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:  # before the start command: motor statuses only
            msg = bus.recv(timeout=0.1)
            assert msg is None or msg.arbitration_id not in AMU_IDS
        bus.send(can.Message(arbitration_id=0x050, data=b"\x01\x01", is_extended_id=False))
        while (msg := bus.recv(timeout=1.0)) is not None and msg.arbitration_id != 0x041:
            pass
        assert msg is not None, "no AMU frame after the start command"
        t0, angles, device_t = time.monotonic(), [], []
        while time.monotonic() - t0 < 3.0:
            msg = bus.recv(timeout=0.5)
            if msg is not None and msg.arbitration_id == 0x041:
                angles.append(decode_amu(CanFrame(0x041, bytes(msg.data))))
            elif msg is not None and (t := _tilt_time_s(msg)) is not None:
                device_t.append(t)
    finally:
        bus.send(can.Message(arbitration_id=0x050, data=b"\x00\x00", is_extended_id=False))
        bus.shutdown()
    rate_hz = len(angles) / (device_t[-1] - device_t[0])  # per second of the devices' own clock
    assert 45.0 <= rate_hz <= 55.0, rate_hz
    assert all(abs(a.roll_deg) < 1.5 for a in angles)  # ramp_pitch: level in roll (+-1 deg error)


def test_plain_serial_client_reads_the_amu_text_port(live_devices):
    _, endpoints, _ = live_devices
    with serial.serial_for_url(endpoints["amu_pty"], baudrate=115200, timeout=0.1) as port:
        assert port.read(4096) == b"", "silent until started"
        port.write(b"t05020707\r")
        data, t0 = b"", time.monotonic()
        while time.monotonic() - t0 < 2.0:
            data += port.read(4096)
        port.write(b"t05020000\r")
    lines = [line for line in data.split(b"\r") if line.count(b",") == 9]
    samples = [decode_text_line(line) for line in lines[1:]]
    # about 100 lines in 2 s; the text carries no time, so the wall window allows for a loaded
    # machine's lag and catch-up (the 50 Hz rate in device time is checked on the CAN stream)
    assert 25 <= len(samples) <= 150, len(samples)
    assert all(abs(s.roll_deg) < 1.5 and abs(s.az_g) > 0.9 for s in samples)
