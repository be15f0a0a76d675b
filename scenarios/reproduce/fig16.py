"""Figure 16 of the paper: the slip ramp on the bench; true slip, raw eq. 4, spline and the filter."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from estimator.slip.travel import TravelConfig, TravelStage
from scenarios.judging.slip_metrics import slip_metrics
from scenarios.reproduce.common import format_table, out_dir_of, print_block
from scenarios.reproduce.slip_common import bench_lines


def compute() -> dict:
    """The slip_ramp run's per-line slip series and their RMSE against the truth (after 3 s)."""
    ref, moving, rover, tl = bench_lines()
    out = {}
    for name in ("M2", "dense"):
        cfg = TravelConfig(matcher=name)
        metrics, arrays = slip_metrics(TravelStage(ref, cfg).run(moving), rover, tl, cfg)
        after = arrays["slip_t_s"] >= tl.move_start_s + 3.0
        rmse = {k: float(np.sqrt(np.nanmean((arrays[k] - arrays["slip_true"])[after] ** 2)))
                for k in ("slip_eq4", "slip_spline", "slip_filter")}
        out[name] = {"rmse": rmse, "metrics": metrics,
                     "series": {k: [float(v) for v in arrays[k]] for k in
                                ("slip_t_s", "slip_true", "slip_eq4", "slip_spline", "slip_filter")}}
    return {"fig16": out, "source": "real bench (PyBullet rays), scenario slip_ramp",
            "move_start_s": tl.move_start_s}


def write_plot(result: dict, path: Path) -> Path:
    """True slip, eq. 4, spline (F-1 + M-2) and the project's filter (dense), offscreen PNG."""
    from scenarios.reproduce.plots import export_png, offscreen_pyqtgraph

    pg = offscreen_pyqtgraph()
    w = pg.PlotWidget(title="Figure 16: slip ratio")
    w.addLegend()
    s_m2, s_d = result["fig16"]["M2"]["series"], result["fig16"]["dense"]["series"]
    t = np.array(s_m2["slip_t_s"]) - result["move_start_s"]
    curves = (("slip_true", s_m2, "k", "true"), ("slip_eq4", s_m2, (180, 180, 180), "eq. 4 (F1+M2)"),
              ("slip_spline", s_m2, "b", "spline (F1+M2)"), ("slip_filter", s_d, "r", "filter (dense)"))
    for key, series, color, label in curves:
        y = np.clip(np.nan_to_num(np.array(series[key]), nan=0.0), -0.5, 1.5)
        w.plot(t, y, pen=pg.mkPen(color, width=2), name=label)
    w.setLabel("bottom", "time since start of the moving part (s)")
    w.setLabel("left", "slip ratio")
    return export_png(w, path)


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce fig16 [--out DIR]``: prints the RMSEs, writes fig16.png, returns JSON."""
    result = compute()
    rows = [[m, *result["fig16"][m]["rmse"].values()] for m in ("M2", "dense")]
    print_block(f"Figure 16 ({result['source']}): slip RMSE after 3 s",
                format_table(["matcher", "eq4", "spline", "filter"], rows))
    out = out_dir_of(args)
    if out is not None:
        result["outputs"] = {"plot": str(write_plot(result, Path(out) / "fig16.png"))}
    return result
