"""SLCAN (Lawicel) codec: golden lines from AMU.md and python-can's slcan encoder format."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols import slcan
from estimator.protocols.slcan import CanFrame, SlcanCommand, SlcanDeframer, SlcanRejected, SlcanReply

AMU_ATTITUDE_LINE = b"t04160A00F6FF0000\r"
"""AMU.md's example: ID 0x041, 6 bytes (roll 10, pitch -10, yaw 0 counts)."""
CERES_MODE_LINE = b"t05020707\r"
"""The AMU-1802 driver's mode command (ID 0x050, 07 07)."""


def test_golden_amu_frame():
    frame = slcan.decode_frame(AMU_ATTITUDE_LINE)
    assert frame == CanFrame(0x041, bytes([0x0A, 0x00, 0xF6, 0xFF, 0x00, 0x00]))
    assert frame.dlc == 6 and not frame.is_extended and not frame.is_remote
    assert slcan.encode_frame(frame) == AMU_ATTITUDE_LINE
    assert slcan.decode_frame(CERES_MODE_LINE) == CanFrame(0x050, b"\x07\x07")


# python-can send(): f"t{id:03X}{dlc:d}" + data.hex().upper(), f"T{id:08X}{dlc:d}...", f"r{id:03X}{dlc:d}",
# f"R{id:08X}{dlc:d}", then CR; its reader takes string[1:4] / [1:9] as id and string[4] / [9] as dlc.
@pytest.mark.parametrize(("frame", "line"), [
    (CanFrame(0x7FF, b"\xde\xad"), b"t7FF2DEAD\r"),
    (CanFrame(0x12345678, b"\x01\x02\x03", is_extended=True), b"T1234567830102 03\r".replace(b" ", b"")),
    (CanFrame(0x123, is_remote=True, dlc=4), b"r1234\r"),
    (CanFrame(0x1ABCDEF0, is_extended=True, is_remote=True, dlc=8), b"R1ABCDEF08\r"),
    (CanFrame(0x000), b"t0000\r"),
])
def test_frames_as_python_can_writes_them(frame, line):
    assert slcan.encode_frame(frame) == line
    assert slcan.decode_frame(line) == frame


def test_decoder_accepts_lower_case_and_timestamps():
    assert slcan.decode_frame(b"t04160a00f6ff0000") == slcan.decode_frame(AMU_ATTITUDE_LINE)
    assert slcan.decode_frame(b"t04160A00F6FF00001A2B\r").data == bytes.fromhex("0A00F6FF0000")


@pytest.mark.parametrize("line", [b"t04", b"t0416", b"t04190011", b"tXYZ0", b"t04160A00F6FF00", b"x0410",
                                  b"T123"])
def test_bad_frames_raise_with_raw_bytes(line):
    with pytest.raises(ProtocolError) as info:
        slcan.decode_frame(line)
    assert info.value.raw == line


def test_frame_validation():
    with pytest.raises(ConfigError, match="arbitration_id"):
        CanFrame(0x800, b"")
    with pytest.raises(ConfigError, match="data"):
        CanFrame(1, bytes(9))
    with pytest.raises(ConfigError, match="dlc"):
        CanFrame(1, b"\x00", dlc=3)


@pytest.mark.parametrize(("command", "line"), [
    (SlcanCommand("S", "8"), b"S8\r"), (SlcanCommand("O"), b"O\r"), (SlcanCommand("C"), b"C\r"),
    (SlcanCommand("V"), b"V\r"), (SlcanCommand("v"), b"v\r"), (SlcanCommand("N"), b"N\r"),
    (SlcanCommand("F"), b"F\r"), (SlcanCommand("Z", "1"), b"Z1\r"), (SlcanCommand("L"), b"L\r"),
    (SlcanCommand("s", "031C"), b"s031C\r"), (SlcanCommand(""), b"\r"),
])
def test_commands(command, line):
    assert slcan.encode_command(command) == line
    assert slcan.decode_command(line) == command


def test_bitrate_codes():
    assert SlcanCommand("S", "8").bitrate() == 1_000_000
    assert SlcanCommand("S", "0").bitrate() == 10_000
    with pytest.raises(ConfigError):
        SlcanCommand("S", "9")
    with pytest.raises(ConfigError, match="allowed"):
        SlcanCommand("Q")


def test_replies():
    assert slcan.decode_reply(b"\r") == slcan.OK
    assert slcan.decode_reply(b"\x07") == slcan.ERROR
    assert slcan.decode_reply(b"z\r") == SlcanReply("ack", "z")
    assert slcan.decode_reply(b"V1013\r") == SlcanReply("version", "1013")
    assert slcan.decode_reply(b"NA123\r") == SlcanReply("serial", "A123")
    assert SlcanReply("version", "1013").encode() == b"V1013\r"  # python-can reads hw 10, sw 13
    assert slcan.ERROR.encode() == b"\x07" and slcan.OK.encode() == b"\r"


def test_adapter_side_deframer_sees_python_can_start_up():
    # python-can's slcanBus(bitrate=1000000): C, S8, "" (no data bit rate), O; then send() of a frame
    stream = b"C\rS8\r\rO\r" + b"t0502" + b"0101\r" + b"junk!\r"
    deframer = SlcanDeframer("adapter")
    items = [item for b in stream for item in deframer.feed(bytes([b]))]
    assert items[:5] == [SlcanCommand("C"), SlcanCommand("S", "8"), SlcanCommand(""), SlcanCommand("O"),
                         CanFrame(0x050, b"\x01\x01")]
    assert isinstance(items[5], SlcanRejected) and items[5].raw == b"junk!"
    assert deframer.stats.frames == 5 and deframer.stats.bad_frames == 1


def test_host_side_deframer():
    stream = b"\r\x07z\r" + AMU_ATTITUDE_LINE * 3 + b"t04\r" + b"V1013\r"
    deframer = SlcanDeframer("host")
    items = deframer.feed(stream)
    assert items[:3] == [slcan.OK, slcan.ERROR, SlcanReply("ack", "z")]
    assert items[3:6] == [slcan.decode_frame(AMU_ATTITUDE_LINE)] * 3
    assert items[6] == SlcanReply("version", "1013")
    assert deframer.stats.bad_frames == 1


def test_deframer_start_mid_frame_and_bounded():
    deframer = SlcanDeframer("host")
    assert deframer.feed(AMU_ATTITUDE_LINE[7:] + AMU_ATTITUDE_LINE) == [slcan.decode_frame(AMU_ATTITUDE_LINE)]
    assert deframer.feed(b"5" * 1000) == []
    assert deframer.stats.overflows == 1 and deframer._lines.pending() == 0
    assert deframer.feed(b"\r" + AMU_ATTITUDE_LINE) == [slcan.decode_frame(AMU_ATTITUDE_LINE)]


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300), st.integers(1, 40))
def test_fuzz_never_crashes_and_frames_reencode(garbage, size):
    for role in ("host", "adapter"):
        deframer = SlcanDeframer(role)
        for i in range(0, len(garbage), size):
            for item in deframer.feed(garbage[i : i + size]):
                if isinstance(item, CanFrame):
                    assert slcan.decode_frame(slcan.encode_frame(item)) == item


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 0x1FFFFFFF), st.binary(max_size=8), st.booleans())
def test_round_trip(ident, data, extended):
    frame = CanFrame(ident if extended else ident & 0x7FF, data, extended)
    assert SlcanDeframer("host").feed(slcan.encode_frame(frame)) == [frame]


def test_cross_check_with_the_unchanged_python_can_client():
    can = pytest.importorskip("can")
    bus = can.Bus(interface="slcan", channel="loop://", bitrate=1_000_000, sleep_after_open=0)
    try:
        port = bus.serialPortOrig
        startup = port.read(port.in_waiting)
        deframer = SlcanDeframer("adapter")
        # set_bitrate(): C, S8, "" (no data bit rate), O; then __init__ opens once more
        assert deframer.feed(startup) == [SlcanCommand("C"), SlcanCommand("S", "8"), SlcanCommand(""),
                                          SlcanCommand("O"), SlcanCommand("O")]
        for msg, frame in [
            (can.Message(arbitration_id=0x050, data=b"\x01\x01", is_extended_id=False),
             CanFrame(0x050, b"\x01\x01")),
            (can.Message(arbitration_id=0x1ABCDE, data=b"\xff" * 8, is_extended_id=True),
             CanFrame(0x1ABCDE, b"\xff" * 8, is_extended=True)),
            (can.Message(arbitration_id=0x7, is_remote_frame=True, dlc=2, is_extended_id=False),
             CanFrame(0x7, is_remote=True, dlc=2)),
        ]:
            bus.send(msg)
            wire = port.read(port.in_waiting)
            assert wire == slcan.encode_frame(frame)
            port.write(wire)  # loop:// echoes it back: python-can decodes our bytes
            got = bus.recv(timeout=1.0)
            seen = (got.arbitration_id, bytes(got.data), got.is_extended_id, got.is_remote_frame, got.dlc)
            assert seen == (frame.arbitration_id, frame.data, frame.is_extended, frame.is_remote, frame.dlc)
    finally:
        bus.shutdown()
