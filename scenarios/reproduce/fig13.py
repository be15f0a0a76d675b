"""Figure 13 of the paper: per-line travel error against a fixed tilt angle (every 5 deg), F-1 + M-2, dense.

Attitude variation up to +-5 deg (random terrains with slopes up to 5 deg), attitude error up to +-1 deg.
Source ``bench`` (default): the PyBullet bench, "undulating" terrain, the standing reference sweep,
then 2 s of no-slip driving with the LRF held at each tilt (about 40 lines; the attitude follows
the terrain, the sensor adds +-1 deg per line); one bench run per tilt and seed, about 2.5 s each.
Source ``synthetic``: the analytic terrain and ray caster of bench.terrain.analytic.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from estimator.errors import ConfigError
from estimator.slip.matchers.paper import FeatureMatchConfig
from estimator.slip.matching import get_matcher
from scenarios.reproduce.common import (
    checks_passed,
    format_table,
    out_dir_of,
    print_block,
    print_checks,
    seeds_of,
    stats_cell,
)
from scenarios.reproduce.fig15 import moving_lines, stats, synthetic_world, travel_errors_mm
from scenarios.reproduce.slip_common import bench_travel_errors_mm, fixed_tilt_run

TILTS_DEG = tuple(range(25, 80, 5))
METHODS = ("F1M2", "F1M2z", "dense")
SOURCES = ("bench", "synthetic")
BENCH_MOVING_S = 2.0


def compute(n_terrains: int = 3, n_lines: int = 8, att_deg: float = 1.0, source: str = "bench",
            tilts_deg: tuple[int, ...] = TILTS_DEG) -> dict:
    """Mean and std of the travel error per fixed tilt angle for F-1 + M-2 (10 features) and dense."""
    if source not in SOURCES:
        raise ConfigError(f"fig13 source={source!r}: valid: {list(SOURCES)}")
    feature = FeatureMatchConfig(n_features=10, attitude_error_deg=att_deg)
    matchers = {"F1M2": get_matcher("M2", feature), "F1M2z": get_matcher("M2z", feature),
                "dense": get_matcher("dense")}
    errs = {k: {t: [] for t in tilts_deg} for k in METHODS}
    for seed in range(n_terrains):
        world = synthetic_world(seed) if source == "synthetic" else None
        for t in tilts_deg:
            if world is None:
                run = fixed_tilt_run(float(t), BENCH_MOVING_S, 3 + seed, att_deg)
                per = bench_travel_errors_mm(matchers, run)
            else:
                lines = moving_lines(world, n_lines, (t, t), att_deg)
                per = {k: travel_errors_mm(m, world[2], lines) for k, m in matchers.items()}
            for k in METHODS:
                errs[k][t].append(per[k])
    fig = {k: {str(t): stats(np.concatenate(v[t])) for t in tilts_deg} for k, v in errs.items()}
    invalid = {k: {str(t): int(np.isnan(np.concatenate(v[t])).sum()) for t in tilts_deg}
               for k, v in errs.items()}
    lines = int(sum(len(a) for a in errs["dense"][tilts_deg[0]]))
    return {"fig13": fig, "invalid_lines": invalid, "checks": _checks(fig, tilts_deg), "source": source,
            "terrains": n_terrains, "lines_per_tilt": lines, "attitude_error_deg": att_deg,
            "tilts_deg": list(tilts_deg),
            "centre_beam_flat_ground_y_m": {str(t): round(1.48 * math.tan(math.radians(t)), 3)
                                            for t in tilts_deg},
            "metric": "mean of |d_est - d_true| and std of d_est - d_true per line, mm"}


def _checks(fig: dict, tilts_deg: tuple[int, ...]) -> dict[str, bool]:
    """Error grows with the tilt (far lines worse than near ones); dense beats F-1 + M-2 at every tilt."""
    m = {k: np.array([np.inf if v[str(t)][0] is None else v[str(t)][0] for t in tilts_deg])
         for k, v in fig.items()}
    near, far = slice(0, 3), slice(-3, None)
    return {
        "F1M2 error grows with the tilt (mean of the 3 farthest > 3 nearest)":
            bool(m["F1M2"][far].mean() > m["F1M2"][near].mean()),
        "dense error grows with the tilt (mean of the 3 farthest > 3 nearest)":
            bool(m["dense"][far].mean() > m["dense"][near].mean()),
        "dense beats F1M2 at every tilt": bool((m["dense"] < m["F1M2"]).all()),
    }


def write_plot(result: dict, path: Path) -> Path:
    """Mean travel error against the tilt angle, F-1 + M-2 and dense (offscreen PNG, log scale)."""
    from scenarios.reproduce.plots import export_png, offscreen_pyqtgraph

    pg = offscreen_pyqtgraph()
    w = pg.PlotWidget(title=f"Figure 13: travel error against tilt angle ({result['source']})")
    w.addLegend()
    for k, c in (("F1M2", "b"), ("F1M2z", (0, 160, 255)), ("dense", "k")):
        y = [max(result["fig13"][k][str(t)][0] or 1e3, 1e-2) for t in result["tilts_deg"]]
        w.plot(list(result["tilts_deg"]), y, pen=pg.mkPen(c, width=2), symbol="o", symbolBrush=c, name=k)
    w.setLogMode(y=True)
    w.setLabel("bottom", "tilt angle (deg from the downward vertical)")
    w.setLabel("left", "mean |travel error| (mm)")
    return export_png(w, path)


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce fig13 [--seeds N] [--out DIR]`` (args.source: bench|synthetic); JSON."""
    result = compute(n_terrains=seeds_of(args, 3), source=getattr(args, "source", None) or "bench")
    rows = [[str(t), *(stats_cell(result["fig13"][k][str(t)]) for k in METHODS)] for t in result["tilts_deg"]]
    print_block(f"Figure 13 ({result['source']}): travel error (mm), mean |e| +- std",
                format_table(["tilt_deg", *METHODS], rows))
    print_checks(result["checks"])
    result["passed"] = checks_passed(result["checks"])
    out = out_dir_of(args)
    if out is not None:
        result["outputs"] = {"plot": str(write_plot(result, Path(out) / "fig13.png"))}
    return result
