"""A run's page with its heaviest figures drawn by a forked helper (scenarios.report.aside) is the page drawn
in turn, byte for byte; a helper that dies leaves the writer to draw them. Checked in a fresh process (a
test worker has threads, where no helper is forked)."""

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
    specs = [s for s in FIGURES if s.name in aside.ASIDE]
    helper = aside.start_aside(RunData(folder), specs, draw_one)
    assert helper is not None, "no helper forked"
    sent = helper.collect()
    assert sorted(sent) == sorted(aside.ASIDE), sent
    assert sent["mesh_errors"].png, sent["mesh_errors"].reason   # drawn by the helper
    dead = aside.start_aside(RunData(folder), specs, lambda spec, data: os._exit(3))
    assert dead is not None and dead.collect() == {}              # the writer draws them again

    def page(made):
        return build_report(RunData(folder), made=made)

    alone = make_figures(RunData(folder), aside=False)
    paired = make_figures(RunData(folder), aside=True)
    assert [(m.name, m.png, m.thumb, m.reason, m.applies) for m in alone] == \\
        [(m.name, m.png, m.thumb, m.reason, m.applies) for m in paired]
    assert page(alone) == page(paired)
    print("same")
""")


def test_the_figures_drawn_aside_are_the_figures_drawn_in_turn(tmp_path):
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
