"""The emulated UXM-30LX-EW behaves as the real sensor does for an outside client: ``rover-bench
devices`` as a child process, driven by plain TCP sockets writing raw SCIP 2.0 bytes.

Facts checked (SCIP 2.0 specification C-42-03320B and the real UXM-30LX-E capture):
- TM0 (time-adjust mode) switches the laser off (spec 8.6; in the capture, BM answers 00 after
  TM0..TM2 although II had said LASR:ON), and no BM is accepted until TM2;
- MD/MS with a number of scans N, sent with the laser off, switches it on and off again after the
  N-th scan (spec 8.1: "switched off after completing the number of scans"); with 00
  it streams until QT;
- a host that left a stream running on the pty (the USB stand-in) and opens it again gets a
  sensor's buffer of old scans, not every scan it missed.
"""

from __future__ import annotations

import socket
import time

import pytest
import serial

from tests import processes
from tests.devices import scip_reply


@pytest.fixture(scope="module")
def endpoints():
    """``rover-bench devices`` (flat_standing) as a child process; its endpoints."""
    with processes.devices("--scenario", "flat_standing") as (_, found):
        yield found


@pytest.fixture
def lrf_addr(endpoints):
    """The LRF's TCP (host, port)."""
    host, port = endpoints["lrf_tcp"].removeprefix("socket://").split(":")
    return host, int(port)


@pytest.fixture
def sock(lrf_addr):
    """A fresh TCP connection to the emulated sensor, its laser first switched off (QT)."""
    with socket.create_connection(lrf_addr, timeout=5) as s:
        assert scip_reply(s, b"QT\n") == b"QT\n00P\n\n"
        yield s


def status(reply: bytes) -> bytes:
    """The two status characters of a reply."""
    return reply.split(b"\n")[1][:2]


def replies(sock: socket.socket, n: int, timeout_s: float = 5.0) -> list[bytes]:
    """The next n replies (each up to its LF LF) from the connection."""
    data, deadline = b"", time.monotonic() + timeout_s
    while data.count(b"\n\n") < n and time.monotonic() < deadline:
        chunk = sock.recv(65536)
        assert chunk, data
        data += chunk
    blocks = data.split(b"\n\n")
    assert len(blocks) > n, f"only {len(blocks) - 1} of {n} replies: {data[-200:]!r}"
    return [b + b"\n\n" for b in blocks[:n]]


def test_time_adjust_mode_switches_the_laser_off(sock):
    assert status(scip_reply(sock, b"BM\n")) == b"00"
    assert b"LASR:ON;" in scip_reply(sock, b"II\n")
    assert status(scip_reply(sock, b"TM0\n")) == b"00"
    assert b"LASR:OFF;" in scip_reply(sock, b"II\n")
    assert status(scip_reply(sock, b"BM\n")) == b"10", "no laser while in time-adjust mode"
    assert status(scip_reply(sock, b"TM1\n")) == b"00"
    assert status(scip_reply(sock, b"TM2\n")) == b"00"
    assert status(scip_reply(sock, b"GD0380038001\n")) == b"10", "laser still off after TM2"
    assert status(scip_reply(sock, b"BM\n")) == b"00", "as in the capture: BM lights it again"


@pytest.mark.parametrize("command", [b"MD0380038101002", b"MS0000076000103"])
def test_md_with_a_scan_count_switches_the_laser_off_after_the_last(sock, command):
    n = int(command[-2:])
    sock.sendall(command + b"\n")
    blocks = replies(sock, n + 1)
    assert blocks[0] == command + b"\n00P\n\n"
    echoes = [b.split(b"\n")[0] for b in blocks[1:]]
    assert echoes == [command[:-2] + b"%02d" % left for left in range(n - 1, -1, -1)]
    assert b"LASR:OFF;" in scip_reply(sock, b"II\n")
    assert status(scip_reply(sock, b"GD0380038001\n")) == b"10"
    assert status(scip_reply(sock, b"BM\n")) == b"00"


def test_md_until_stopped_keeps_the_laser_on(sock):
    sock.sendall(b"MD0380038001000\n")
    blocks = replies(sock, 4)
    assert [status(b) for b in blocks] == [b"00", b"99", b"99", b"99"]
    assert all(b.startswith(b"MD0380038001000\n") for b in blocks)
    sock.sendall(b"QT\n")
    data, deadline = b"", time.monotonic() + 5.0
    while b"QT\n00P\n\n" not in data and time.monotonic() < deadline:  # scans may come first
        data += sock.recv(65536)
    assert data.endswith(b"QT\n00P\n\n"), data[-200:]
    assert status(scip_reply(sock, b"BM\n")) == b"00"


def test_a_host_that_left_a_stream_running_gets_a_buffer_of_old_scans_not_seconds(endpoints):
    lrf_pty = endpoints["lrf_pty"]  # the USB stand-in
    with serial.serial_for_url(lrf_pty, baudrate=115200, timeout=0.05) as port:
        port.write(b"MD0000076000000\n")  # full scans until stopped, and the host goes away
        time.sleep(0.2)
    time.sleep(6.0)
    with serial.serial_for_url(lrf_pty, baudrate=115200, timeout=0.05) as port:
        port.write(b"QT\n")
        data, deadline = b"", time.monotonic() + 10.0
        while b"QT\n00P\n\n" not in data and time.monotonic() < deadline:
            data += port.read(65536)
    assert data.endswith(b"QT\n00P\n\n"), data[-200:]
    old = [b for b in data.split(b"\n\n") if b.startswith(b"MD0000076000000\n99b\n")]
    # the 6 s held about 120 scans (of 2382 bytes) before; now 64 kB (27 scans) beyond the kernel's
    assert len(old) <= 35, f"{len(old)} old scans before the QT reply"


def test_line_ends_split_and_joined_commands_and_garbage_are_answered_in_order(sock):
    sock.sendall(b"V")
    time.sleep(0.05)
    sock.sendall(b"V\nPP\rII\r\n\x00\xff\x80\nQT\n")  # split, CR, CRLF, binary garbage, several at once
    got = replies(sock, 5)
    assert [b.split(b"\n")[0][:2] for b in got] == [b"VV", b"PP", b"II", b"\x00\xff", b"QT"]
    assert [status(b) for b in got] == [b"00", b"00", b"00", b"0E", b"00"]
    sock.sendall(b"x" * 100_000 + b"\nVV\n")  # an endless line is refused, the next one answered
    assert replies(sock, 1)[0].startswith(b"VV\n00P\n")
