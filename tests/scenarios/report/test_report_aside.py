"""A run's page drawn by the writer and a forked helper together (scenarios.report.aside) is the page drawn
in turn, byte for byte, each figure drawn once; a helper that dies leaves the writer to draw what it took.
Checked in a fresh process (a test worker has threads, where no helper is forked)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

CHECK = textwrap.dedent("""
    import os, sys
    from pathlib import Path
    from scenarios.report import aside
    from scenarios.report.data import RunData
    from scenarios.report.figures import FIGURES
    from scenarios.report.run_report import build_report, draw_one, make_figures

    folder = Path(sys.argv[1])
    assert aside.helper_possible(), "no helper can be forked here"
    writer, by = os.getpid(), {}

    def traced(spec, data):
        by[spec.name] = os.getpid()
        return draw_one(spec, data)

    sent = aside._shared(RunData(folder), FIGURES, traced)
    assert sorted(sent) == list(range(len(FIGURES))), sent      # every figure drawn once, by one of the two
    mesh = [m for m in sent.values() if m.name == "mesh_errors"][0]
    assert mesh.png, mesh.reason

    def dies(spec, data):                                         # the helper dies on its first figure
        if os.getpid() != writer:
            os._exit(3)
        return draw_one(spec, data)

    alone = make_figures(RunData(folder), aside=False)
    paired = aside.draw_all(RunData(folder), FIGURES, draw_one, only_idle=False)
    assert [m.name for m in make_figures(RunData(folder))] == [s.name for s in FIGURES]  # helper or not
    lost = aside.draw_all(RunData(folder), FIGURES, dies, only_idle=False)
    key = [(m.name, m.png, m.thumb, m.reason, m.applies) for m in alone]
    assert key == [(m.name, m.png, m.thumb, m.reason, m.applies) for m in paired]
    assert key == [(m.name, m.png, m.thumb, m.reason, m.applies) for m in lost]
    assert build_report(RunData(folder), made=alone) == build_report(RunData(folder), made=paired)
    print("same")
""")


def test_the_figures_drawn_by_two_processes_are_the_figures_drawn_in_turn(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    criteria = [{"text": "compensated_mesh_error_mm <= 25", "passed": False, "value": 44.6,
                 "metric": "compensated_mesh_error_mm", "threshold": 25.0, "op": "<=", "note": ""}]
    metrics = {"compensated_mesh_error_mm": 44.6, "compensated_mesh_error_std_mm": 3.1,
               "uncompensated_mesh_error_mm": 310.0, "uncompensated_mesh_error_std_mm": 40.0}
    result = {"scenario": "ramp_pitch", "passed": False, "seed": 1, "mode": "direct", "criteria": criteria,
              "metrics": metrics, "outputs": {}, "duration_wall_s": 2.0, "error": None, "seeds": {}}
    (folder / "result.json").write_text(json.dumps(result), encoding="utf-8")
    done = subprocess.run([sys.executable, "-c", CHECK, str(folder)], capture_output=True, text=True,
                          timeout=600, check=False, cwd=Path(__file__).resolve().parents[3])
    assert done.returncode == 0 and done.stdout.strip() == "same", done.stdout + done.stderr
