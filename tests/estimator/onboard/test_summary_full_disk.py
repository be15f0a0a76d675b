"""The onboard's summary survives a full disk: its room is taken when the run starts (a provisional
summary.json), and the summary at the end is written over it, whole if it fits, else its essentials."""

from __future__ import annotations

import json

import pytest

from estimator.errors import DiskFullError
from estimator.onboard.results import (
    SUMMARY_FILE,
    SUMMARY_RESERVED_BYTES,
    load_summary,
    reserve_summary,
    write_summary,
)
from tests.disks import fill, small_disk


def _summary(extra_bytes: int = 0) -> dict:
    return {"stopped_by": "disk_full", "disk_full": "disk full: cannot write lines_moving.00003.npz",
            "lines_processed": 412, "lines_lost": 0, "plan_done": False, "padding": "p" * extra_bytes}


def test_a_provisional_summary_is_read_as_none_written(tmp_path):
    reserve_summary(tmp_path)
    assert (tmp_path / SUMMARY_FILE).stat().st_size == SUMMARY_RESERVED_BYTES
    with pytest.raises(FileNotFoundError, match="wrote no summary"):
        load_summary(tmp_path)
    write_summary(tmp_path, _summary())
    assert load_summary(tmp_path)["lines_processed"] == 412


def test_on_a_full_disk_the_summary_takes_its_reserved_room():
    with small_disk("256k") as disk:
        reserve_summary(disk)
        fill(disk)
        write_summary(disk, _summary())
        assert load_summary(disk) == _summary()
        assert not [p.name for p in disk.iterdir() if p.name.endswith(".tmp")]


def test_a_summary_too_big_for_its_room_keeps_its_essentials_on_a_full_disk():
    with small_disk("256k") as disk:
        reserve_summary(disk)
        fill(disk)
        write_summary(disk, _summary(extra_bytes=2 * SUMMARY_RESERVED_BYTES))
        summary = json.loads((disk / SUMMARY_FILE).read_text(encoding="utf-8"))
        assert summary["stopped_by"] == "disk_full" and summary["lines_processed"] == 412
        assert "padding" not in summary and "disk full" in summary["truncated"]


def test_without_its_room_a_full_disk_is_a_disk_full_error_naming_the_summary():
    with small_disk("256k") as disk:
        fill(disk)
        with pytest.raises(DiskFullError, match=r"summary\.json"):
            write_summary(disk, _summary())
