"""report.html and index.html from run folders made by hand: every criterion in words with its unit and
by how much it missed, a figure that cannot be made says why (never a broken image), the paper's values
beside a paper scenario's, the index's failed criteria with their thumbnails, an error row's traceback,
and nothing that reaches the network."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from scenarios.report.criteria import miss_of, shown, unit_of
from scenarios.report.index import build_index, write_index
from scenarios.report.paper import paper_rows
from scenarios.report.run_report import REPORT_INDEX, write_report


def criterion(metric: str, op: str, limit, value, passed: bool, note: str = "") -> dict:
    return {"text": f"{metric} {op} {limit}", "passed": passed, "value": value, "metric": metric,
            "threshold": limit, "op": op, "note": note}


def run_folder(root: Path, name: str, criteria: list[dict], *, error: str | None = None,
               faults: list[dict] | None = None, metrics: dict | None = None) -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    result = {"scenario": name, "passed": error is None and all(c["passed"] for c in criteria), "seed": 1,
              "mode": "direct", "criteria": criteria, "metrics": metrics or {}, "outputs": {},
              "duration_wall_s": 2.0, "error": error, "seeds": {},
              **({"faults": faults} if faults else {}),
              "provenance": {"project": {"version": "0.3.0", "commit": "abc", "tree": "clean"},
                             "scenario": {"source": "x.toml", "overrides": {}, "toml": "[scenario]\n",
                                          "sha256": "00"}, "seed": 1, "seeds": {}}}
    (folder / "result.json").write_text(json.dumps(result), encoding="utf-8")
    return folder


def images(page: str) -> list[str]:
    return re.findall(r'<img[^>]*src="([^"]*)"', page)


@pytest.mark.parametrize(("value", "op", "limit", "said"), [
    (44.57, "<=", 5.0, "39.57 mm over (791 % of the limit)"),
    (100.0, ">=", 150.0, "50 mm short (33 % of the limit)"),
    (-0.56, "within", [-0.5, 1.0], "0.06 mm below the lower limit -0.5"),
    (1.2, "within", [-0.5, 1.0], "0.2 mm above the upper limit 1"),
    (3.0, "==", 0.0, "off by 3 mm"),
    (4.0, "<=", 5.0, ""),
    (None, "<=", 5.0, "not measured"),
])
def test_a_criterion_says_by_how_much_it_missed(value, op, limit, said):
    assert miss_of(value, op, limit, "mm") == said


def test_units_come_from_the_metric_names():
    assert [unit_of(m) for m in ("compensated_mesh_error_mm", "warning_delay_s", "pitch_max_deg",
                                 "lines_lost", "slip_rmse")] == ["mm", "s", "deg", "", ""]
    row = shown(criterion("warning_delay_s", "within", [-0.5, 1.0], -0.56, False))
    assert (row.measured, row.limit, row.miss) == ("-0.56 s", "within [-0.5, 1] s",
                                                   "0.06 s below the lower limit -0.5")


def test_a_report_of_a_folder_without_data_says_why_each_figure_is_missing(tmp_path):
    faults = [{"target": "lrf", "kind": "silent", "start_s": 3.0, "index": 0, "begin_s": 14.0, "end_s": 15.0,
               "effects": {"scans_silenced": 20}}]
    folder = run_folder(tmp_path, "lrf_silent", [criterion("lines_lost", "==", 0, 0.0, True),
                                                 criterion("slip_rmse", "<=", 0.1, None, False,
                                                           "metric 'slip_rmse' missing")],
                        faults=faults, metrics={"sim_s": 30.0, "faults_origin_s": 2.0})
    page = write_report(folder).read_text(encoding="utf-8")
    assert "lrf_silent" in page and ">FAIL<" in page and "Criteria: 1 of 2 passed" in page
    assert "not measured" in page and "metric &#x27;slip_rmse&#x27; missing" in page
    assert all(src.startswith("data:image/png;base64,") and len(src) > 200 for src in images(page))
    assert len(images(page)) == 2  # the criteria and the fault timeline: the only figures this folder allows
    for why in ("Figure not available: the run wrote no reconstruction.npz",
                "Figure not available: the run wrote no truth.npz"):
        assert why in page
    assert not re.search(r'(src|href)="https?:', page), "the page reaches for the network"
    side = json.loads((folder / REPORT_INDEX).read_text())
    assert side["criteria_figures"] == {"lines_lost": "criteria", "slip_rmse": "criteria"}


def test_an_error_report_carries_its_traceback(tmp_path):
    folder = run_folder(tmp_path, "crash", [], error="FileExistsError: onboard")
    page = write_report(folder, traceback="Traceback (most recent call last):\n  boom").read_text()
    assert ">ERROR<" in page and "the run could not run: FileExistsError: onboard" in page
    assert "Traceback (most recent call last):\n  boom" in page and images(page) == []
    assert "Figure not available: the run judged no criterion: FileExistsError: onboard" in page


def test_the_paper_beside_a_paper_scenario():
    metrics = {"compensated_mesh_error_mm": 18.4, "uncompensated_mesh_error_mm": 279.2, "pitch_min_deg": 9.5}
    title, rows = paper_rows("ramp_pitch", metrics, None)
    assert "Figure 9" in title
    by = {r.quantity.split(" (")[0]: r for r in rows}
    assert (by["mean |Z - Z'| compensated"].paper, by["mean |Z - Z'| compensated"].run) == ("about 20 mm",
                                                                                            "18.4 mm")
    assert by["mean |Z - Z'| uncompensated"].paper == "about 300 mm"
    assert by["pitch min during the drive"].paper == "9.5 / 9.8 deg"
    assert by["roll max during the drive"].run == "not measured"
    assert paper_rows("flat_standing", {}, None) is None
    t = np.linspace(0, 30, 301)
    arrays = {"slip_t_s": t, "slip_true": np.clip(t / 30, 0, 1), "slip_filter": np.clip(t / 30, 0, 1) + 0.01,
              "slip_eq4": np.clip(t / 30, 0, 1) + np.sin(t * 7), "slip_spline": np.clip(t / 30, 0, 1) + 0.02}
    title, rows = paper_rows("slip_ramp", {"slip_rmse": 0.01}, arrays)
    assert "Figure 16" in title and "RMSE eq. 4 0.7" in rows[0].run and "filter 0.01" in rows[0].run


def test_the_index_names_the_failed_criterion_by_how_much_with_its_thumbnail(tmp_path):
    good = run_folder(tmp_path, "good", [criterion("compensated_mesh_error_mm", "<=", 5.0, 1.0, True)],
                      metrics={"compensated_mesh_error_mm": 1.0, "compensated_mesh_error_std_mm": 0.5})
    bad = run_folder(tmp_path, "noisy", [criterion("compensated_mesh_error_mm", "<=", 5.0, 44.57, False)],
                     metrics={"compensated_mesh_error_mm": 44.57, "compensated_mesh_error_std_mm": 20.0})
    crash = run_folder(tmp_path, "crash", [], error="FileExistsError: onboard")
    for folder in (good, bad):
        write_report(folder)

    def row(name, folder, verdict, failed=(), error=None, traceback=None):
        return {"name": name, "scenario": "flat_standing", "seed": 0, "mode": "direct", "verdict": verdict,
                "criteria_passed": 0 if failed or error else 1, "criteria": 0 if error else 1,
                "failed": list(failed), "error": error, "traceback": traceback, "folder": str(folder),
                "wall_s": 2.0}
    failed = {"metric": "compensated_mesh_error_mm", "text": "the scan lies on the mesh", "measured": 44.57,
              "op": "<=", "limit": 5.0, "note": "", "message": "measured 44.57, limit <= 5"}
    document = {"suite": {"name": "mini", "jobs": 2}, "verdict": "error", "exit_code": 3,
                "counts": {"pass": 1, "fail": 1, "error": 1}, "wall_s": 9.0, "runs_wall_s": 6.0,
                "runs": [row("good", good, "pass"), row("noisy", bad, "fail", [failed]),
                         row("crash", crash, "error", error="FileExistsError: onboard",
                             traceback="Traceback (most recent call last):\n  boom")]}
    page = write_index(tmp_path, document).read_text(encoding="utf-8")
    assert "2 of 3 runs did not pass: noisy: compensated_mesh_error_mm measured 44.57, limit &lt;= 5" in page
    assert "measured <b>44.57 mm</b>, limit &lt;= 5 mm: <b>39.57 mm over (791 % of the limit)</b>" in page
    thumbs = re.findall(r'<a href="([^"]*)"><img class="thumb" src="(data:image/png;base64,[^"]+)"', page)
    assert [href for href, _ in thumbs] == ["noisy/report.html#fig-mesh_errors"]
    assert '<a href="good/report.html">good</a>' in page
    assert "Traceback of crash" in page and "boom" in page
    assert "Traceback (most recent call last):\n  boom" in (crash / "report.html").read_text()
    assert build_index(document, tmp_path).count("<tr") == 5  # head, 3 runs, the crash's traceback


def test_a_figure_is_drawn_once_into_its_png_and_its_thumbnail():
    import io

    from PIL import Image

    from scenarios.report.figures import DPI, WIDTH_IN, new_figure
    from scenarios.report.run_report import THUMB_WIDTH_PX, render

    fig, axes = new_figure(1, 3.0)
    axes[0, 0].plot([0.0, 1.0], [0.0, 1.0], label="a line")
    axes[0, 0].set_title("a title", y=1.0)
    png, thumb = render(fig)
    with Image.open(io.BytesIO(png)) as full, Image.open(io.BytesIO(thumb)) as small:
        assert full.format == small.format == "PNG" and full.mode == small.mode == "RGB"
        assert full.size == (round(WIDTH_IN * DPI), round(3.0 * DPI))
        assert small.size[0] == THUMB_WIDTH_PX and abs(small.size[1] - 3.0 / WIDTH_IN * THUMB_WIDTH_PX) <= 1
        assert full.getpixel((2, 2)) == (255, 255, 255)  # the figure's white background, opaque
