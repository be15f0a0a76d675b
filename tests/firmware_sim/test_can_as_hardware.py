"""The emulated SLCAN adapter and its CAN bus behave as real hardware does for an outside client:
``rover-bench devices`` as a child process, driven by python-can's own ``slcan`` interface and by
plain pyserial writing Lawicel commands.

- The bus runs at 1 Mbit/s (AMU.md). An adapter opened at another bit rate hears nothing and
  reaches nobody, as a real one on a mismatched bus does; its status flags (``F``) show the bus error.
- A host that leaves the channel open and goes away (closes the port, or holds it without reading,
  then closes it) finds, when it opens the port again, no more than an adapter's receive FIFO of
  old frames (whole lines), not the seconds of traffic it missed.
"""

from __future__ import annotations

import time

import can
import pytest
import serial

from tests import processes

TILT_STATUS_ID = 0x101
"""motors.dbc TiltStatus, sent every 20 ms (its DeviceTime in bytes 2..4, ms)."""
AMU_IDS = (0x041, 0x042, 0x043)


@pytest.fixture(scope="module")
def can_pty():
    """``rover-bench devices`` (flat_standing) as a child process; the CAN adapter's pty."""
    with processes.devices("--scenario", "flat_standing") as (_, endpoints):
        yield endpoints["can_pty"]


def _frames(bus: can.BusABC, duration_s: float) -> list[can.Message]:
    out, end = [], time.monotonic() + duration_s
    while time.monotonic() < end:
        msg = bus.recv(timeout=0.1)
        if msg is not None:
            out.append(msg)
    return out


def _lawicel(port: serial.Serial, command: bytes, wait_s: float = 0.3) -> bytes:
    """Send one command line and return what came back within wait_s (frames included)."""
    port.write(command + b"\r")
    out, end = b"", time.monotonic() + wait_s
    while time.monotonic() < end:
        out += port.read(4096)
    return out


def _flags(answer: bytes) -> bytes:
    """The two hex digits of the one ``Fxx`` line in an answer (frames may come around it)."""
    lines = [line for line in answer.split(b"\r") if line.startswith(b"F") and len(line) == 3]
    assert len(lines) == 1, answer[:200]
    return lines[0][1:]


def test_a_mismatched_bit_rate_hears_nothing_and_reaches_nobody(can_pty):
    slow = can.Bus(interface="slcan", channel=can_pty, bitrate=500_000, sleep_after_open=0)
    try:
        slow.send(can.Message(arbitration_id=0x050, data=b"\x01\x01", is_extended_id=False))
        assert _frames(slow, 1.0) == [], "frames at 500 kbit/s from a 1 Mbit/s bus"
    finally:
        slow.shutdown()
    right = can.Bus(interface="slcan", channel=can_pty, bitrate=1_000_000, sleep_after_open=0)
    try:
        ids = {m.arbitration_id for m in _frames(right, 1.0)}
        assert TILT_STATUS_ID in ids, ids
        assert not ids & set(AMU_IDS), "the AMU got a start command sent at the wrong bit rate"
    finally:
        right.shutdown()


def test_status_flags_show_a_bus_error_at_the_wrong_bit_rate(can_pty):
    with serial.serial_for_url(can_pty, baudrate=115200, timeout=0.02) as port:
        _lawicel(port, b"C")
        assert [_lawicel(port, c) for c in (b"V", b"v", b"N")] == [b"V1013\r", b"v1013\r", b"NRB01\r"]
        assert _lawicel(port, b"S6") == b"\r"
        assert _lawicel(port, b"O") == b"\r"
        flags = _flags(_lawicel(port, b"F"))
        assert int(flags, 16) & 0x80, f"bus error bit (BEI) not set: F{flags!r}"
        assert _lawicel(port, b"C") == b"\r"
        assert _lawicel(port, b"S8") == b"\r"
        opened = _lawicel(port, b"O")
        assert opened.startswith(b"\r") and b"t101" in opened
        assert _flags(_lawicel(port, b"F")) == b"00"
        _lawicel(port, b"C")


@pytest.mark.parametrize("away", ["port_closed", "port_open_unread"])
def test_a_host_that_left_the_channel_open_comes_back_to_a_fifo_of_old_frames_not_seconds(can_pty, away):
    with serial.serial_for_url(can_pty, baudrate=115200, timeout=0.02) as port:
        _lawicel(port, b"C")
        _lawicel(port, b"S8")
        port.write(b"O\r")  # and the host stops reading, leaving the channel open
        if away == "port_open_unread":
            time.sleep(8.0)
    if away == "port_closed":  # a client that died without C
        time.sleep(8.0)
    bus = can.Bus(interface="slcan", channel=can_pty, bitrate=1_000_000, sleep_after_open=0)
    try:
        got = _frames(bus, 1.0)
    finally:
        bus.shutdown()
    tilt = [int.from_bytes(bytes(m.data)[2:5], "little") for m in got if m.arbitration_id == TILT_STATUS_ID]
    assert tilt, "no tilt status after reopening"
    stale = sum(1 for t_ms in tilt if t_ms < tilt[-1] - 2000)
    # the tilt status is 1 of the 5 frames per 20 ms: a FIFO of ~90 frame lines holds ~19 of them
    # (the port kept every frame of the 8 s, some 250 tilt statuses more than 2 s old, before)
    assert stale <= 30, f"{stale} tilt statuses more than 2 s old after reopening (of {len(tilt)})"
