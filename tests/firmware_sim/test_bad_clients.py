"""Emulators a bad client cannot break: the SLCAN adapter answers every bad line with BEL and takes
CR, LF and CRLF; the LRF's TCP endpoint serves several clients independently, an idle or
non-reading one locks nobody out, and one connection too many is refused cleanly."""

from __future__ import annotations

import socket
import time

import can
import pytest
import serial

from firmware_sim.backends import ScriptedLrf
from firmware_sim.can.bus import CanBus
from firmware_sim.can.slcan_adapter import SlcanAdapter
from firmware_sim.port_io import Outbox
from firmware_sim.ports import MAX_TCP_CLIENTS, PtyPort
from firmware_sim.scip.sensor import ScipSensor
from tests.devices import scip_reply, served_lrf


@pytest.fixture
def adapter_port(tmp_path):
    adapter = SlcanAdapter(CanBus())
    pty = PtyPort(tmp_path, "can", adapter.connect).start()
    with serial.serial_for_url(pty.path, baudrate=115200, timeout=0.05) as port:
        yield adapter, port
    pty.stop()


def _answers(port: serial.Serial, data: bytes, n: int) -> bytes:
    port.write(data)
    out, deadline = b"", time.monotonic() + 3.0
    while len(out) < n and time.monotonic() < deadline:
        out += port.read(64)
    return out


@pytest.mark.parametrize("ending", [b"\r", b"\n", b"\r\n"])
def test_adapter_takes_every_line_ending(adapter_port, ending):
    adapter, port = adapter_port
    assert _answers(port, b"S8" + ending + b"O" + ending + b"V" + ending, 8) == b"\r\rV1013\r"
    assert adapter.is_open and adapter.bitrate == 1_000_000


def test_adapter_answers_bel_to_every_bad_line(adapter_port):
    adapter, port = adapter_port
    bad = [b"X" * 40, b"t12", b"t0413AABBCCDD", b"\x00\xff\x10", b"Qzz"]
    assert _answers(port, b"".join(line + b"\r" for line in bad), len(bad)) == b"\x07" * len(bad)
    assert _answers(port, b"V\r", 6) == b"V1013\r", "still answering after the bad lines"
    assert adapter.rejected == len(bad)


def test_python_can_works_after_garbage_on_the_line(adapter_port):
    adapter, port = adapter_port
    port.write(b"garbage without end" * 10)  # then python-can opens the same adapter and sends CR
    bus = can.Bus(interface="slcan", channel=port.port, bitrate=1_000_000, sleep_after_open=0)
    try:
        bus.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
        deadline = time.monotonic() + 3.0
        while adapter.bus.frames_carried == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        bus.shutdown()
    assert adapter.bus.frames_carried == 1


@pytest.fixture
def lrf_tcp(wall_clock):
    sensor = ScipSensor(ScriptedLrf(wall_clock))
    with served_lrf(sensor, wall_clock) as (server, _):
        yield server


def test_idle_and_non_reading_clients_lock_nobody_out(lrf_tcp):
    host, port = "127.0.0.1", lrf_tcp.port
    idle = socket.create_connection((host, port), timeout=5)
    hog = socket.create_connection((host, port), timeout=5)
    hog.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    hog.sendall(b"MD0000076000000\n")  # streams forever, and this client never reads
    try:
        time.sleep(0.5)
        with socket.create_connection((host, port), timeout=5) as third:
            assert scip_reply(third, b"PP\n").startswith(b"PP\n00P\n")
            scan = scip_reply(third, b"GD0000076001\n")
            assert scan.startswith(b"GD0000076001\n00P\n") and len(scan) > 2000
    finally:
        idle.close()
        hog.close()


def test_one_client_too_many_is_refused_cleanly(lrf_tcp):
    clients = [socket.create_connection(("127.0.0.1", lrf_tcp.port), timeout=5)
               for _ in range(MAX_TCP_CLIENTS)]
    try:
        for c in clients:
            assert scip_reply(c, b"VV\n").startswith(b"VV\n00P\n")
        with socket.create_connection(("127.0.0.1", lrf_tcp.port), timeout=5) as extra:
            assert extra.recv(10) == b"", "closed at once, not left hanging"
        clients.pop().close()
        time.sleep(0.3)  # the server notices the close
        with socket.create_connection(("127.0.0.1", lrf_tcp.port), timeout=5) as again:
            assert scip_reply(again, b"VV\n").startswith(b"VV\n00P\n")
    finally:
        for c in clients:
            c.close()


def test_a_full_outbox_drops_whole_messages_never_a_torn_one():
    outbox = Outbox(lambda: None, limit_bytes=100)
    taken = bytearray()
    outbox.direct = lambda data: (taken.extend(data[:7]), 7)[1]  # the peer takes 7 bytes, then is full
    messages = [b"MSG%02d:" % i + b"x" * 20 + b"\n" for i in range(10)]  # 27 bytes each
    for m in messages:
        outbox.put(m)
    while (sent := outbox.send_with(lambda data: len(data))):
        taken += sent
    assert bytes(taken) == b"".join(messages[:3]), "the rest of the first, then whole ones up to the limit"
    assert (outbox.dropped_messages, outbox.dropped_bytes) == (7, 7 * 27)
