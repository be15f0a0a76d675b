"""tools/fault_table.py on a hand-made suite folder: one row per run with the stated behaviour of its
scenario file, the measured times and line counts, the verdict and failed criteria, the command and the
commit; a folder without suite.json is refused (exit 2)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
import fault_table

SCENARIO = """# The LRF drops scans.
# Stated behaviour: the onboard counts each dropped scan lost
# and keeps running (exit 0).
# What the wire cannot show: nothing.

extends = "fault_base"

[scenario]
name = "lrf_drop"
description = "drops"
"""
PLAIN = '[scenario]\nname = "amu_silent"\ndescription = "The AMU silent | exit 3"\n'


def suite_folder(tmp_path: Path) -> Path:
    """A suite folder of two runs: one pass, one fail, each with its scenario file and result.json."""
    (tmp_path / "lrf_drop.toml").write_text(SCENARIO, encoding="utf-8")
    (tmp_path / "amu_silent.toml").write_text(PLAIN, encoding="utf-8")
    out = tmp_path / "suite"
    runs = []
    results = {
        "lrf_drop": {"metrics": {"fault_notice_s": 0.412, "fault_recover_s": float("inf"),
                                 "onboard_lines_used": 500, "onboard_lines_rejected": 40,
                                 "onboard_lines_lost": 31, "onboard_exit_code": 0},
                     "faults": [{"target": "lrf", "kind": "drop", "effects": {"scans_dropped": 31}}]},
        "amu_silent": {"metrics": {"onboard_exit_code": 0, "onboard_lines_used": 12},
                       "faults": [{"target": "amu", "kind": "silent", "effects": {}}]},
    }
    for name, verdict in (("lrf_drop", "pass"), ("amu_silent", "fail")):
        (out / name).mkdir(parents=True)
        (out / name / "result.json").write_text(json.dumps(results[name]), encoding="utf-8")
        failed = [] if verdict == "pass" else [{"metric": "onboard_exit_code",
                                                "message": "measured 0, limit == 3"}]
        runs.append({"name": name, "scenario": name, "source": str(tmp_path / f"{name}.toml"),
                     "verdict": verdict, "failed": failed, "result": str(out / name / "result.json")})
    suite = {"verdict": "fail", "counts": {"pass": 1, "fail": 1, "error": 0}, "wall_s": 123.4,
             "project": {"commit": "abc123", "tree": "clean", "version": "0.2.0"},
             "host": {"cpus": 2}, "runs": runs}
    (out / "suite.json").write_text(json.dumps(suite), encoding="utf-8")
    return out


def test_one_row_per_fault_with_the_stated_behaviour_and_the_measures(tmp_path):
    rows = fault_table.table(json.loads((suite_folder(tmp_path) / "suite.json").read_text()), tmp_path)
    assert rows[0] == ["`lrf.drop` (lrf_drop)", "the onboard counts each dropped scan lost and keeps running "
                       "(exit 0).", "0.41", "never", "500 / 40 / 31", "0", "PASS", ""]
    assert rows[1][:2] == ["`amu.silent` (amu_silent)", "The AMU silent | exit 3"]
    assert rows[1][2:] == ["-", "-", "12 / - / -", "0", "FAIL", "onboard_exit_code measured 0, limit == 3"]


def test_the_page_names_the_command_and_the_commit(tmp_path):
    folder = suite_folder(tmp_path)
    target = tmp_path / "docs" / "faults.md"
    command = "rover-bench run --suite x"
    assert fault_table.main([str(folder), "--out", str(target), "--command", command]) == 0
    text = target.read_text(encoding="utf-8")
    assert "`rover-bench run --suite x`" in text and "`abc123`" in text and "1 pass, 1 fail" in text
    table_lines = [line for line in text.splitlines() if line.startswith("| `")]
    assert len(table_lines) == 2 and "The AMU silent \\| exit 3" in table_lines[1]


def test_a_folder_without_suite_json_is_refused(tmp_path, capsys):
    assert fault_table.main([str(tmp_path), "--out", str(tmp_path / "x.md")]) == 2
    assert "suite.json" in capsys.readouterr().err and not (tmp_path / "x.md").exists()


@pytest.mark.parametrize(("value", "text"),
                         [(None, "-"), (float("inf"), "never"), (3.0, "3"), (0.456, "0.46")])
def test_cells(value, text):
    assert fault_table.number(value) == text
