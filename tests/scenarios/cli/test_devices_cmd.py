"""`rover-bench devices`: one JSON line of endpoints, real ports that answer, a clean stop on SIGTERM."""

from __future__ import annotations

import signal
import socket
import time
from pathlib import Path

import can
import pytest

from estimator.protocols.amu import decode_amu
from estimator.protocols.slcan import CanFrame
from tests import processes
from tests.devices import scip_reply

pytestmark = pytest.mark.paced


@pytest.fixture
def devices():
    """The devices command as a child process; stopped by its own pid."""
    with processes.devices("--scenario", "flat_standing", "--speed", "1") as running:
        yield running


def _scip(url: str, command: bytes) -> bytes:
    """Send one SCIP command over TCP and read its reply up to LF LF."""
    host, port = url.removeprefix("socket://").split(":")
    with socket.create_connection((host, int(port)), timeout=5) as sock:
        return scip_reply(sock, command)


def test_devices_print_endpoints_that_answer_and_stop_cleanly(devices):
    proc, endpoints = devices
    assert {"lrf_tcp", "lrf_pty", "can_pty"} <= set(endpoints)
    assert Path(endpoints["lrf_pty"]).exists() and Path(endpoints["can_pty"]).exists()
    reply = _scip(endpoints["lrf_tcp"], b"PP\n")
    assert reply.startswith(b"PP\n00P\n") and b"AFRT:380;" in reply and b"AMAX:760;" in reply
    bus = can.Bus(interface="slcan", channel=endpoints["can_pty"], bitrate=1_000_000, sleep_after_open=0)
    try:
        bus.send(can.Message(arbitration_id=0x050, data=b"\x01\x01", is_extended_id=False))
        deadline, ids = time.monotonic() + 10, set()
        while time.monotonic() < deadline and 0x041 not in ids:
            msg = bus.recv(timeout=1.0)
            if msg is not None:
                ids.add(msg.arbitration_id)
        assert 0x041 in ids, ids
        angles = decode_amu(CanFrame(0x041, bytes(msg.data)))
        assert abs(angles.roll_deg) < 0.5 and abs(angles.pitch_deg) < 0.5  # level on flat ground
    finally:
        bus.shutdown()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=15) == 0
    assert not Path(endpoints["can_pty"]).exists(), "the pty link is removed on stop"
