"""The SCIP session's answers to malformed and stateful commands (ManualClock, no ports)."""

from __future__ import annotations

import pytest

from firmware_sim.backends import ManualClock, ScriptedLrf
from firmware_sim.scip.sensor import ScipSensor, ScipSensorConfig


def make(boot_counter_ms: int = 0):
    clock = ManualClock(0.0)
    sensor = ScipSensor(ScriptedLrf(clock), ScipSensorConfig(boot_counter_ms=boot_counter_ms))
    out: list[bytes] = []
    return clock, sensor, sensor.connect(out.append), out


def status_of(reply: bytes) -> bytes:
    return reply.split(b"\n")[1][:2]


@pytest.mark.parametrize(("line", "status"), [
    (b"XX", b"0E"), (b"%ST", b"0E"), (b"M", b"0E"),
    (b"GD000007600", b"0C"), (b"MD000007600100", b"0C"), (b"TM", b"0C"),
    (b"VVX", b"0D"), (b"GD00000760011", b"0D"), (b"MD00000760010000", b"0D"),
    (b"GDx000076001", b"01"), (b"GD0000x76001", b"02"), (b"GD00000760x1", b"03"),
    (b"MD00000760a1000", b"03"), (b"MD0000076001x00", b"06"), (b"MD00000760010x0", b"07"),
    (b"GD0000076101", b"04"), (b"MD0000090001000", b"04"), (b"GD0100005001", b"05"),
    (b"VV;" + b"a" * 17, b"0G"), (b"VV;bad!", b"0H"), (b"TM3", b"01"), (b"HS2", b"01"),
    (b"CR00", b"04"), (b"GD0000076001", b"10"), (b"TM1", b"04"), (b"TM2", b"03"), (b"QT", b"00"),
])
def test_bad_commands_get_their_status_and_serving_goes_on(line, status):
    _, _, session, out = make()
    session.feed(line + b"\n")
    assert len(out) == 1
    assert out[0].startswith(line + b"\n") and out[0].endswith(b"\n\n")
    assert status_of(out[0]) == status
    session.feed(b"VV\n")
    assert status_of(out[1]) == b"00"


def test_rb_twice_within_a_second_reboots():
    clock, sensor, session, out = make()
    session.feed(b"MD0000076001000\n")
    assert sensor.laser_on
    session.feed(b"RB\n")
    clock.advance(0.5)
    session.feed(b"RB\n")
    assert [status_of(r) for r in out[1:]] == [b"01", b"00"]
    assert not sensor.laser_on and session.stream is None and sensor.reboots == 1
    session.feed(b"RB\n")
    clock.advance(1.5)
    session.feed(b"RB\n")
    assert [status_of(r) for r in out[3:]] == [b"01", b"01"]


def test_tm_modes_and_timer():
    clock, _, session, out = make()
    clock.advance(1.234)
    for cmd in (b"TM0", b"TM0", b"TM1", b"TM2"):
        session.feed(cmd + b"\n")
    assert [status_of(r) for r in out] == [b"00", b"02", b"00", b"00"]
    stamp = out[2].split(b"\n")[2][:4]
    assert sum((c - 0x30) << (6 * (3 - i)) for i, c in enumerate(stamp)) == 1234


def test_timestamp_wraps_at_24_bits_and_ii_between_scans():
    clock, sensor, session, out = make(boot_counter_ms=(1 << 24) - 60)
    session.feed(b"MD0380038001000\n")
    for _ in range(4):
        sensor.tick(clock.advance(0.05))
        session.feed(b"II\n")
    stamps = []
    for reply in out[1:]:
        lines = reply.split(b"\n")
        if lines[0].startswith(b"MD"):
            stamps.append(sum((c - 0x30) << (6 * (3 - i)) for i, c in enumerate(lines[2][:4])))
        else:
            assert lines[0] == b"II" and b"LASR:ON;9" in lines
    assert stamps[:3] == [(1 << 24) - 60, (1 << 24) - 10, 40]
    assert [r.split(b"\n")[0][:2] for r in out[1:]][:4] == [b"MD", b"II", b"MD", b"II"]


@pytest.mark.parametrize("stop", [b"QT", b"RS"])
def test_the_sensor_says_it_streams_from_an_md_answered_00_until_the_stream_stops(stop):
    _, sensor, session, out = make()
    assert not sensor.streaming()
    session.feed(b"MD000007600100\n")  # malformed (0C): no stream
    assert not sensor.streaming()
    session.feed(b"MD0000076001000\n")
    assert status_of(out[-1]) == b"00" and sensor.streaming()
    session.feed(stop + b"\n")
    assert not sensor.streaming()
