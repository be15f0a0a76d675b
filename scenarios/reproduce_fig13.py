"""Figure 13 of the paper: per-line travel error against a fixed tilt angle (every 5 deg), F-1 + M-2, dense.

Attitude variation up to +-5 deg (random terrains with slopes up to 5 deg), attitude error up to +-1 deg.
Source: the synthetic terrain and ray caster (see scenarios.reproduce_fig15 for why not the bench).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from estimator.matching import MatchConfig, get_matcher
from scenarios.reproduce_common import checks_passed, format_table, out_dir_of, print_block, seeds_of
from scenarios.reproduce_fig15 import SOURCE, moving_lines, stats, synthetic_world, travel_errors_mm

TILTS_DEG = tuple(range(25, 80, 5))
METHODS = ("F1M2", "best")


def compute(n_terrains: int = 3, n_lines: int = 8, att_deg: float = 1.0) -> dict:
    """Mean and std of the travel error per fixed tilt angle for F-1 + M-2 (10 features) and dense."""
    matchers = {"F1M2": get_matcher("M2", MatchConfig(n_features=10, attitude_error_deg=att_deg)),
                "best": get_matcher("dense")}
    errs = {k: {t: [] for t in TILTS_DEG} for k in METHODS}
    for seed in range(n_terrains):
        world = synthetic_world(seed)
        for t in TILTS_DEG:
            lines = moving_lines(world, n_lines, (t, t), att_deg)
            for k, m in matchers.items():
                errs[k][t].append(travel_errors_mm(m, world[2], lines))
    fig = {k: {str(t): stats(np.concatenate(v[t])) for t in TILTS_DEG} for k, v in errs.items()}
    return {"fig13": fig, "checks": _checks(fig), "source": SOURCE, "terrains": n_terrains,
            "lines_per_tilt": n_lines, "attitude_error_deg": att_deg, "tilts_deg": list(TILTS_DEG),
            "metric": "mean of |d_est - d_true| and std of d_est - d_true per line, mm"}


def _checks(fig: dict) -> dict[str, bool]:
    """Error grows with the tilt (far lines worse than near ones); dense beats F-1 + M-2 at every tilt."""
    m = {k: np.array([np.inf if v[str(t)][0] is None else v[str(t)][0] for t in TILTS_DEG])
         for k, v in fig.items()}
    near, far = slice(0, 3), slice(-3, None)
    return {
        "F1M2 error grows with the tilt (mean of the 3 farthest > 3 nearest)":
            bool(m["F1M2"][far].mean() > m["F1M2"][near].mean()),
        "best error grows with the tilt (mean of the 3 farthest > 3 nearest)":
            bool(m["best"][far].mean() > m["best"][near].mean()),
        "best beats F1M2 at every tilt": bool((m["best"] < m["F1M2"]).all()),
    }


def write_plot(result: dict, path: Path) -> Path:
    """Mean travel error against the tilt angle, F-1 + M-2 and dense (offscreen PNG, log scale)."""
    from scenarios.plots import _export, _pg

    pg = _pg()
    w = pg.PlotWidget(title=f"Figure 13: travel error against tilt angle ({result['source']})")
    w.addLegend()
    for k, c in (("F1M2", "b"), ("best", "k")):
        y = [max(result["fig13"][k][str(t)][0] or 1e3, 1e-2) for t in TILTS_DEG]
        w.plot(list(TILTS_DEG), y, pen=pg.mkPen(c, width=2), symbol="o", symbolBrush=c, name=k)
    w.setLogMode(y=True)
    w.setLabel("bottom", "tilt angle (deg from the downward vertical)")
    w.setLabel("left", "mean |travel error| (mm)")
    path.parent.mkdir(parents=True, exist_ok=True)
    return _export(w, path)


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce fig13 [--seeds N] [--out DIR]``: table, checks, fig13.png; returns JSON."""
    result = compute(n_terrains=seeds_of(args, 3))
    rows = [[str(t), *(f"{result['fig13'][k][str(t)][0]:.1f}+-{result['fig13'][k][str(t)][1]:.1f}"
                       for k in METHODS)] for t in TILTS_DEG]
    print_block(f"Figure 13 ({result['source']}): travel error (mm), mean |e| +- std",
                format_table(["tilt_deg", *METHODS], rows))
    print_block("checks", "\n".join(f"{'ok ' if v else 'NO '} {k}" for k, v in result["checks"].items()))
    result["passed"] = checks_passed(result["checks"])
    out = out_dir_of(args)
    if out is not None:
        result["outputs"] = {"plot": str(write_plot(result, Path(out) / "fig13.png"))}
    return result
