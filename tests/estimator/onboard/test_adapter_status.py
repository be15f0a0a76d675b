"""The SLCAN adapter's status flags (Lawicel F), read beside python-can's slcan, are faults of the bus."""

from __future__ import annotations

import can
import pytest

from estimator.drivers.slcan_status import STATUS_REQUEST, StatusReplies, flag_names
from estimator.onboard.adapter_status import STATUS_POLL_S, AdapterStatus


def test_replies_are_picked_out_of_frames_acks_and_bells_across_chunks():
    replies = StatusReplies()
    stream = b"t10042823BC02\rz\rFA4\r\x07F00\rt1102DC00\rF2"
    replies.feed(stream)
    replies.feed(b"4\rt1004")
    replies.feed(b"F01\r\r")  # inside a frame line: no reply
    assert replies.take() == [0xA4, 0x00, 0x24]
    assert replies.take() == []
    assert replies.seen == 3


def test_flag_names_of_a_bus_off_and_an_error_passive():
    assert flag_names(0xA4) == ["error_warning", "error_passive", "bus_error"]
    assert flag_names(0x24) == ["error_warning", "error_passive"]
    assert flag_names(0x00) == []


class Port:
    """A port with the onboard's reader: what was written, replies fed by the test."""

    def __init__(self) -> None:
        self.status_replies = StatusReplies()
        self.written: list[bytes] = []
        self.gone = False

    def write(self, data: bytes) -> int:
        if self.gone:
            raise OSError("port gone")
        self.written.append(data)
        return len(data)


def test_the_onboard_asks_every_interval_and_reports_each_flag_set_as_a_fault_of_the_bus():
    now = [0.0]
    seen: list[tuple[str, str, float]] = []
    port = Port()
    status = AdapterStatus(lambda: port, lambda: now[0], lambda kind, dev: seen.append((kind, dev, now[0])))
    status.poll()
    assert port.written == [STATUS_REQUEST]
    now[0] = STATUS_POLL_S / 2
    status.poll()
    assert port.written == [STATUS_REQUEST], "not before the interval"
    port.status_replies.feed(b"\rF00\r")
    now[0] = STATUS_POLL_S
    status.poll()
    assert seen == [] and len(port.written) == 2
    port.status_replies.feed(b"FA4\r")
    now[0] = 2 * STATUS_POLL_S
    status.poll()
    assert {(k, d) for k, d, _ in seen} == {("bus_error", "can"), ("error_passive", "can"),
                                            ("error_warning", "can")}
    assert status.summary() == {"requests": 3, "replies": 2, "flagged": 1, "last_flags": 0xA4}
    port.gone = True
    now[0] = 3 * STATUS_POLL_S
    status.poll()  # a port that went away is the bus's to reopen: no error here
    assert status.requests == 3


@pytest.mark.parametrize("port", [None, object(), can.Bus(interface="virtual", channel="h19")],
                         ids=["no bus", "no reader", "virtual bus"])
def test_a_port_without_the_reader_is_never_asked(port):
    status = AdapterStatus(lambda: port, lambda: 1.0, lambda kind, dev: None)
    status.poll()
    assert status.requests == 0
    if isinstance(port, can.BusABC):
        port.shutdown()


def test_the_buffered_port_feeds_the_reader_from_what_python_can_reads(tmp_path):
    """Over a pty: python-can's slcan client reads the bytes (frames and an F reply) through buffered://,
    gets its frame, passes over the reply; the port's reader has it."""
    import os
    import pty

    from estimator.drivers.transport import buffered_channel

    master, slave = pty.openpty()
    try:
        bus = can.Bus(interface="slcan", channel=buffered_channel(os.ttyname(slave)), sleep_after_open=0)
        try:
            os.write(master, b"t1231AA\rF24\rt1231BB\r")
            got = [bus.recv(timeout=2.0), bus.recv(timeout=2.0)]
            assert [bytes(m.data) for m in got if m is not None] == [b"\xaa", b"\xbb"]
            assert bus.serialPortOrig.status_replies.take() == [0x24]
        finally:
            bus.shutdown()
    finally:
        os.close(master)
        os.close(slave)
