"""Recordings: round trip, and a truncated or corrupted file read up to the damage, never wrongly."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from estimator.errors import ConfigError
from estimator.protocols import recording as rc


def _write(path: Path, n: int = 3000) -> list[rc.RecordedMessage]:
    w = rc.RecordingWriter(path, "schema", clock_ns=iter(range(10**9, 10**10)).__next__)
    for i in range(n):
        w.add(rc.TELEMETRY, bytes([i % 251]) * 37)
        w.add(rc.raw_topic("can", "from_device"), f"t{i:05d}\r".encode())
    w.metadata("onboard_config", {"text": "[lrf]\n"})
    w.close()
    w.add(rc.TELEMETRY, b"late")  # ignored after close
    return rc.read_recording(path).messages


def test_round_trip(tmp_path: Path) -> None:
    msgs = _write(tmp_path / "r.mcap")
    rec = rc.read_recording(tmp_path / "r.mcap")
    assert rec.complete and not rec.damaged and len(msgs) == 6000
    assert rec.counts() == {rc.TELEMETRY: 3000, "/raw/can/from_device": 3000}
    assert rec.topic("/raw/can/from_device")[2].data == b"t00002\r"
    assert [m.log_time_ns for m in msgs] == sorted(m.log_time_ns for m in msgs)
    assert rec.metadata["onboard_config"]["text"] == "[lrf]\n"


def test_truncated_file_reads_up_to_the_damage(tmp_path: Path) -> None:
    full = _write(tmp_path / "r.mcap")
    data = (tmp_path / "r.mcap").read_bytes()
    for cut in (len(data) // 3, len(data) // 2, len(data) - 7):
        (tmp_path / "t.mcap").write_bytes(data[:cut])
        rec = rc.read_recording(tmp_path / "t.mcap")
        assert rec.damaged and not rec.complete and rec.damage
        assert rec.messages == full[:len(rec.messages)]
        assert len(rec.messages) > 0.9 * len(full) * cut / len(data) - 2 * rc.CHUNK_BYTES / 40


def test_corruption_never_yields_wrong_messages(tmp_path: Path) -> None:
    full = _write(tmp_path / "r.mcap")
    data = (tmp_path / "r.mcap").read_bytes()
    rnd = random.Random(7)
    damaged = 0
    for _ in range(40):
        bad = bytearray(data)
        bad[rnd.randrange(16, len(bad) // 2)] ^= 0xA5
        (tmp_path / "c.mcap").write_bytes(bad)
        rec = rc.read_recording(tmp_path / "c.mcap")
        assert rec.messages == full[:len(rec.messages)]
        damaged += rec.damaged
    assert damaged >= 3  # flips in index records are harmless; in chunks they are caught


def test_garbage_and_missing_file(tmp_path: Path) -> None:
    (tmp_path / "g.mcap").write_bytes(b"not an mcap file at all")
    assert rc.read_recording(tmp_path / "g.mcap").damaged
    with pytest.raises(ConfigError, match="cannot read"):
        rc.read_recording(tmp_path / "none.mcap")
    with pytest.raises(ConfigError, match="allowed ports"):
        rc.raw_topic("gps", "from_device")
