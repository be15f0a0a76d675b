"""result.json on a disk that fills: its room is taken before the run; the result is written over it, or,
should the whole one find no room, a small one (verdict, criteria, error) that says what it left out."""

from __future__ import annotations

import errno
import json

import pytest

from estimator.errors import DiskFullError
from scenarios.cli import result_file
from scenarios.format.loader import load_scenario
from scenarios.judging.results import RESULT_FILE, RunResult


@pytest.fixture
def scenario():
    return load_scenario("flat_standing")


def _result(scenario, error=None) -> RunResult:
    return RunResult.judge(scenario.name, scenario.seed, scenario.mode, [], metrics={"sim_s": 3.0},
                           outputs={"truth": "truth.npz"}, duration_wall_s=1.0, error=error)


def test_the_reserved_result_is_provisional_and_the_final_one_replaces_it_whole(tmp_path, scenario):
    path = result_file.reserve(tmp_path, scenario)
    assert path.stat().st_size == result_file.RESERVED_BYTES
    provisional = json.loads(path.read_text(encoding="utf-8"))
    assert provisional["provisional"] is True and provisional["passed"] is False
    result_file.write_final(_result(scenario), tmp_path, {"seed": 0})
    final = json.loads((tmp_path / RESULT_FILE).read_text(encoding="utf-8"))
    assert "provisional" not in final and final["metrics"] == {"sim_s": 3.0} and final["provenance"]


def test_on_a_full_disk_the_small_result_takes_the_reserved_room(tmp_path, scenario, monkeypatch):
    """The first write (the whole result) is refused with ENOSPC, as on a full disk (injected)."""
    result_file.reserve(tmp_path, scenario)
    real, calls = result_file._write_over, []

    def full_once(path, text):
        calls.append(len(text))
        if len(calls) == 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, text)
    monkeypatch.setattr(result_file, "_write_over", full_once)
    result_file.write_final(_result(scenario, "disk full: cannot write x"), tmp_path, {"big": "x" * 10})
    small = json.loads((tmp_path / RESULT_FILE).read_text(encoding="utf-8"))
    assert small["error"] == "disk full: cannot write x" and "metrics" not in small
    assert "provenance" not in small and "disk full: cannot write" in small["truncated"]


def test_no_room_for_the_reservation_is_a_disk_full_error_naming_the_file(tmp_path, scenario, monkeypatch):
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")
    with monkeypatch.context() as patched, pytest.raises(DiskFullError) as raised:
        patched.setattr("builtins.open", full)
        result_file.reserve(tmp_path, scenario)
    assert str(raised.value).startswith(f"disk full: cannot write {tmp_path / RESULT_FILE}: No space left")
    assert not (tmp_path / RESULT_FILE).exists()
