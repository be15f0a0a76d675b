"""Figure 16 of the paper: the slip ramp on the bench; true slip, raw eq. 4, spline and the filter.

The paper's claims are checked on the means over ``--seeds`` terrains (default 1): raw equation 4 is
far too noisy, the spline approaches the truth as time goes on, and the project's filter (dense)
beats the paper's spline (F-1 + M-2) within the project's target.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from estimator.slip.travel import TravelConfig, TravelStage
from scenarios.judging.slip_metrics import slip_metrics
from scenarios.reproduce.common import (
    checks_passed,
    format_table,
    out_dir_of,
    print_block,
    print_checks,
    seeds_of,
)
from scenarios.reproduce.slip_common import bench_lines

MATCHERS = ("M2", "M2z", "dense")
"""F-1 + the paper's M-2, F-1 + the project's M-2 with a height-offset fit, and the dense matcher."""
SERIES = ("slip_eq4", "slip_spline", "slip_filter")
SETTLE_S = 3.0
FILTER_TARGET = 0.05
"""The project's target for the filtered slip RMSE with dense (slip_ramp's criterion)."""


def _rmse(err: np.ndarray) -> float:
    return float(np.sqrt(np.nanmean(err**2))) if np.isfinite(err).any() else float("nan")


def _one_seed(seed_offset: int) -> dict:
    """Per matcher: the RMSE of each series after 3 s, and of the spline over each half of that time."""
    ref, moving, rover, tl = bench_lines(seed_offset=seed_offset)
    out = {}
    for name in MATCHERS:
        cfg = TravelConfig(matcher=name)
        metrics, arrays = slip_metrics(TravelStage(ref, cfg).run(moving), rover, tl, cfg)
        t, after = arrays["slip_t_s"], arrays["slip_t_s"] >= tl.move_start_s + SETTLE_S
        err = {k: arrays[k] - arrays["slip_true"] for k in SERIES}
        mid = 0.5 * (t[after].min() + t[after].max()) if after.any() else np.inf
        out[name] = {"rmse": {k: _rmse(err[k][after]) for k in SERIES},
                     "spline_halves": [_rmse(err["slip_spline"][after & (t < mid)]),
                                       _rmse(err["slip_spline"][after & (t >= mid)])],
                     "metrics": metrics,
                     "series": {k: [float(v) for v in arrays[k]] for k in ("slip_t_s", "slip_true", *SERIES)}}
    out["move_start_s"] = tl.move_start_s
    return out


def compute(seeds: int = 1) -> dict:
    """slip_ramp on ``seeds`` terrains: the slip series of each matcher, their RMSE against the truth."""
    runs = [_one_seed(k) for k in range(seeds)]
    mean = {m: {k: float(np.mean([r[m]["rmse"][k] for r in runs])) for k in SERIES} for m in MATCHERS}
    halves = {m: [float(np.mean([r[m]["spline_halves"][i] for r in runs])) for i in (0, 1)] for m in MATCHERS}
    return {"fig16": runs[0], "rmse_mean": mean, "spline_halves_mean": halves, "seeds": seeds,
            "rmse_per_seed": [{m: r[m]["rmse"] for m in MATCHERS} for r in runs],
            "checks": _checks(mean, halves), "source": "real bench (PyBullet rays), scenario slip_ramp",
            "move_start_s": runs[0]["move_start_s"]}


def _checks(mean: dict, halves: dict) -> dict[str, bool]:
    """The paper's claims on Figure 16 and the project's target, each a measured comparison (seed means)."""
    out = {}
    for m in ("M2", "M2z"):
        out[f"raw eq. 4 is far noisier than the spline (F1+{m}, at least 2x)"] = bool(
            mean[m]["slip_eq4"] > 2 * mean[m]["slip_spline"])
        out[f"the spline approaches the truth as time goes on (F1+{m}: 2nd half < 1st half)"] = bool(
            halves[m][1] < halves[m][0])
    return {
        **out,
        "the project's filter with dense beats the paper's spline (F1+M2)": bool(
            mean["dense"]["slip_filter"] < mean["M2"]["slip_spline"]),
        f"the filter with dense: slip RMSE <= {FILTER_TARGET}": bool(
            mean["dense"]["slip_filter"] <= FILTER_TARGET),
    }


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
    """``rover-bench reproduce fig16 [--seeds N] [--out DIR]``: the RMSEs and checks, fig16.png, JSON."""
    result = compute(seeds_of(args, 1))
    rows = [[m, *(round(v, 3) for v in result["rmse_mean"][m].values())] for m in MATCHERS]
    print_block(f"Figure 16 ({result['source']}, {result['seeds']} seed(s)): slip RMSE after 3 s",
                format_table(["matcher", "eq4", "spline", "filter"], rows))
    print_checks(result["checks"])
    result["passed"] = checks_passed(result["checks"])
    out = out_dir_of(args)
    if out is not None:
        result["outputs"] = {"plot": str(write_plot(result, Path(out) / "fig16.png"))}
    return result
