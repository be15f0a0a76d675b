"""Figure 15 of the paper: per-line travel error against the number of features, F-1/F-2 x M-1/M-2 and dense.

Source: the synthetic terrain and vectorised ray caster of scenarios.synthetic_terrain (10 random
terrains, slopes up to 5 deg, bumps), not the PyBullet bench: ten standing sweeps plus hundreds of
moving lines on the bench take far longer than the run-time budget of a reproduction.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from estimator.matching import MatchConfig, MatchPrior, get_matcher
from estimator.refmap import ReferenceMap
from scenarios.reproduce_common import checks_passed, format_table, out_dir_of, print_block, seeds_of
from scenarios.synthetic_terrain import (
    Sensor,
    Terrain,
    pose_on,
    reference_lines,
    scan_line,
    truth_offset,
)

FEATURE_COUNTS = (2, 4, 10, 20)
COMBOS = {"F1M1": ("F1", "M1"), "F1M2": ("F1", "M2"), "F2M1": ("F2", "M1"), "F2M2": ("F2", "M2")}
SOURCE = "synthetic"
RANGE_NOISE_M = 0.002
STEP_M = 0.002
"""Travel per line (no slip): commanded and true."""


def synthetic_world(seed: int, noise_m: float = RANGE_NOISE_M) -> tuple:
    """Terrain, standing pose and reference map of random terrain ``seed`` (seeded)."""
    ter = Terrain.random(100 + seed)
    p0 = pose_on(ter, 0.0, 0.0)
    rng = np.random.default_rng(seed)
    return ter, p0, ReferenceMap.from_lines(reference_lines(ter, p0, rng, Sensor(noise_m))), rng


def moving_lines(world: tuple, n_lines: int, tilt_deg: tuple[float, float], att_deg: float) -> list:
    """No-slip lines (STEP_M apart) with their true previous and current positions."""
    ter, p0, _, rng = world
    out = []
    for i in range(1, n_lines + 1):
        prev, pose = pose_on(ter, 0.0, STEP_M * (i - 1)), pose_on(ter, 0.0, STEP_M * i)
        line = scan_line(ter, pose, np.deg2rad(rng.uniform(*tilt_deg)), rng, Sensor(RANGE_NOISE_M, att_deg))
        out.append((line, truth_offset(prev, p0), truth_offset(pose, p0)))
    return out


def travel_errors_mm(matcher, refmap, lines: list, prior_off_m: float = 0.0) -> np.ndarray:
    """Per-line travel error d_est - d_true (mm; NaN for a flagged no-estimate)."""
    out = []
    for line, prev, cur in lines:
        prior = MatchPrior(prev[1] + prior_off_m, STEP_M, 0.0, prev[2])
        est = matcher.match(line, refmap, prior)
        d_true = (cur[1] - prev[1] - prior_off_m) / np.cos(line.pitch_rad)
        out.append(1e3 * (est.d_m - d_true) if est.valid else np.nan)
    return np.array(out)


def stats(err_mm: np.ndarray) -> list[float]:
    """[mean |error|, std of the error] in mm over the valid lines ([None, None] when none is valid)."""
    e = err_mm[np.isfinite(err_mm)]
    return [round(float(np.mean(np.abs(e))), 3), round(float(np.std(e)), 3)] if e.size else [None, None]


def compute(n_terrains: int = 10, n_lines: int = 20, att_deg: float = 1.0) -> dict:
    """Mean and std of the travel error per method and feature count; dense accuracy with a 15 cm prior."""
    errs: dict[str, dict[int, list]] = {k: {n: [] for n in FEATURE_COUNTS} for k in COMBOS}
    best, best_off = [], []
    dense = get_matcher("dense")
    for seed in range(n_terrains):
        world = synthetic_world(seed)
        rm, lines = world[2], moving_lines(world, n_lines, (40.0, 60.0), att_deg)
        for name, (feat, meth) in COMBOS.items():
            for n in FEATURE_COUNTS:
                m = get_matcher(meth, MatchConfig(n_features=n, features=feat, attitude_error_deg=att_deg))
                errs[name][n].append(travel_errors_mm(m, rm, lines))
        best.append(travel_errors_mm(dense, rm, lines))
        best_off.append(travel_errors_mm(dense, rm, lines, prior_off_m=0.15))
    fig = {k: {str(n): stats(np.concatenate(v[n])) for n in FEATURE_COUNTS} for k, v in errs.items()}
    b, b_off = np.concatenate(best), np.concatenate(best_off)
    fig["best"] = {str(n): stats(b) for n in FEATURE_COUNTS}
    summary = {"rmse_mm": _rmse(b), "rmse_prior_15cm_mm": _rmse(b_off),
               "within_10mm_prior_15cm": float(np.mean(np.abs(np.nan_to_num(b_off, nan=1e9)) < 10.0)),
               "invalid": int(np.isnan(b).sum() + np.isnan(b_off).sum())}
    rmse10 = {k: _rmse(np.concatenate(v[10])) for k, v in errs.items()}
    invalid = {k: {str(n): int(np.isnan(np.concatenate(v[n])).sum()) for n in FEATURE_COUNTS}
               for k, v in errs.items()}
    return {"fig15": fig, "best_summary": summary, "rmse_10_features_mm": rmse10, "invalid_lines": invalid,
            "checks": _checks(fig, summary, rmse10), "source": SOURCE, "terrains": n_terrains,
            "lines_per_terrain": n_lines, "attitude_error_deg": att_deg, "range_noise_m": RANGE_NOISE_M,
            "metric": "mean of |d_est - d_true| and std of d_est - d_true per line, mm"}


def _rmse(e: np.ndarray) -> float:
    """RMSE of the finite errors."""
    return round(float(np.sqrt(np.nanmean(e**2))), 3)


def _checks(fig: dict, summary: dict, rmse10: dict) -> dict[str, bool]:
    """The paper's character and the project's targets, each a measured comparison."""
    m = {k: {n: np.inf if v[str(n)][0] is None else v[str(n)][0] for n in FEATURE_COUNTS}
         for k, v in fig.items()}
    return {
        "M2 beats M1 with F1 (10 features)": bool(m["F1M2"][10] < m["F1M1"][10]),
        "M2 beats M1 with F2 (10 features)": bool(m["F2M2"][10] < m["F2M1"][10]),
        "more features help F1M2 (2 -> 10)": bool(m["F1M2"][10] < m["F1M2"][2]),
        "little gain from 10 to 20 (F1M2)": bool(abs(m["F1M2"][2] - m["F1M2"][10])
                                                 > abs(m["F1M2"][10] - m["F1M2"][20])),
        "best beats F1M2 (10 features)": bool(m["best"][10] < m["F1M2"][10]
                                              and summary["rmse_mm"] < rmse10["F1M2"]),
        "best RMSE <= 5 mm": bool(summary["rmse_mm"] <= 5.0),
        "best >= 99 % within 10 mm with a 15 cm prior error": bool(summary["within_10mm_prior_15cm"] >= 0.99),
    }


def write_plot(result: dict, path: Path) -> Path:
    """Mean travel error against the number of features, one curve per method (offscreen PNG)."""
    from scenarios.plots import _export, _pg

    pg = _pg()
    w = pg.PlotWidget(title=f"Figure 15: travel error per line ({result['source']})")
    w.addLegend()
    colours = {"F1M1": "r", "F1M2": "b", "F2M1": (230, 140, 0), "F2M2": "g", "best": "k"}
    for k, c in colours.items():
        y = [np.nan if (v := result["fig15"][k][str(n)][0]) is None else v for n in FEATURE_COUNTS]
        w.plot(list(FEATURE_COUNTS), y, pen=pg.mkPen(c, width=2), symbol="o", symbolBrush=c, name=k)
    w.setLabel("bottom", "number of feature points")
    w.setLabel("left", "mean |travel error| (mm)")
    path.parent.mkdir(parents=True, exist_ok=True)
    return _export(w, path)


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce fig15 [--seeds N] [--out DIR]``: table, checks, fig15.png; returns JSON."""
    result = compute(n_terrains=seeds_of(args, 10))
    rows = [[k, *(f"{v[str(n)][0]:.1f}+-{v[str(n)][1]:.1f}" for n in FEATURE_COUNTS)]
            for k, v in result["fig15"].items()]
    print_block(f"Figure 15 ({result['source']}): travel error (mm), mean |e| +- std",
                format_table(["method", *map(str, FEATURE_COUNTS)], rows))
    print_block("checks", "\n".join(f"{'ok ' if v else 'NO '} {k}" for k, v in result["checks"].items()))
    result["passed"] = checks_passed(result["checks"])
    out = out_dir_of(args)
    if out is not None:
        result["outputs"] = {"plot": str(write_plot(result, Path(out) / "fig15.png"))}
    return result
