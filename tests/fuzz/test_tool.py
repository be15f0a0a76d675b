"""tools/fuzz.py (make fuzz) from the outside: its JSON on stdout (the decoders' import banners kept off
it), the figures per decoder, the report file, and exit 2 for a target that does not exist."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

TOOL = Path(__file__).resolve().parents[2] / "tools" / "fuzz.py"


def test_the_tool_reports_each_decoder_as_json(tmp_path):
    args = ["--inputs", "40", "--seed", "3", "--only", "amu_frame", "motor_frame", "--out", str(tmp_path)]
    proc = subprocess.run([sys.executable, str(TOOL), *args], capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert [t["target"] for t in report["targets"]] == ["amu_frame", "motor_frame"]
    assert all(t["inputs"] == 40 and t["unexpected_exceptions"] == 0 and t["hangs"] == 0
               for t in report["targets"])
    assert report["total_inputs"] == 80 and report["seed"] == 3
    assert json.loads((tmp_path / "report.json").read_text()) == report
    assert json.loads((tmp_path / "amu_frame.json").read_text())["inputs"] == 40


def test_an_unknown_target_is_exit_2_naming_the_known_ones(tmp_path):
    proc = subprocess.run([sys.executable, str(TOOL), "--only", "no_such", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 2
    assert "unknown fuzz target(s) no_such" in proc.stderr and "scip_reply_deframer" in proc.stderr
