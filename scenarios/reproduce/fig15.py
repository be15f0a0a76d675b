"""Figure 15 of the paper: per-line travel error against the number of features, F-1/F-2 x M-1/M-2 and dense.

Source ``bench`` (default): the PyBullet bench ("undulating" terrain, one per seed, 10 seeds), the
standing sweep, then 2 s of no-slip driving at each held tilt of BENCH_TILTS_DEG (one run each,
the attitude varying with the terrain, the sensor error +-1 deg per line); about 11 s a terrain.
Source ``synthetic``: the analytic terrain and vectorised ray caster of
bench.terrain.analytic (10 random terrains, slopes up to 5 deg, bumps, tilt 40..60 deg).
M-1 flags the lines where no feature meets its profile; the means over each method's own valid
lines are compared, and also over the lines every feature method estimates ("common").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bench.terrain.analytic import AnalyticTerrain, pose_on
from estimator.errors import ConfigError
from estimator.slip.matchers.paper import FeatureMatchConfig
from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.reference.refmap import ReferenceMap
from scenarios.reproduce.common import (
    checks_passed,
    format_table,
    out_dir_of,
    print_block,
    print_checks,
    seeds_of,
    stats_cell,
    within_10mm,
)
from scenarios.reproduce.slip_common import bench_travel_errors_mm, fixed_tilt_run, terrain_map
from scenarios.runners.synthetic_lines import Sensor, reference_lines, scan_line, truth_offset

FEATURE_COUNTS = (2, 4, 10, 20)
COMBOS = {"F1M1": ("F1", "M1"), "F1M2": ("F1", "M2"), "F1M2z": ("F1", "M2z"), "F2M1": ("F2", "M1"),
          "F2M2": ("F2", "M2"), "F2M2z": ("F2", "M2z")}
"""Feature extractor x matcher: the paper's M-1 and M-2, and the project's M-2 with a height-offset fit."""
SOURCES = ("synthetic", "bench")
BENCH_TILTS_DEG = (40.0, 50.0, 60.0)
RANGE_NOISE_M = 0.002
STEP_M = 0.002
"""Travel per line (no slip): commanded and true."""
BENCH_MOVING_S = 2.0


def synthetic_world(seed: int, noise_m: float = RANGE_NOISE_M) -> tuple:
    """AnalyticTerrain, standing pose and reference map of random terrain ``seed`` (seeded)."""
    ter = AnalyticTerrain.random(100 + seed)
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


def _matchers(att_deg: float) -> dict:
    """Every (combination, feature count) matcher and the dense one, by result key."""
    out = {(name, n): get_matcher(meth, FeatureMatchConfig(n_features=n, features=feat,
                                                           attitude_error_deg=att_deg))
           for name, (feat, meth) in COMBOS.items() for n in FEATURE_COUNTS}
    out["dense"] = get_matcher("dense")
    return out


def _terrain_errors(seed: int, n_lines: int, att_deg: float, source: str, matchers: dict):
    """Per-line errors of every matcher on one terrain; of dense with a 15 cm prior offset ("dense") and,
    on the bench, of dense against the terrain itself as the map ("terrain_map")."""
    dense = {"dense": matchers["dense"]}
    if source == "synthetic":
        world = synthetic_world(seed)
        rm, lines = world[2], moving_lines(world, n_lines, (40.0, 60.0), att_deg)
        return ({k: travel_errors_mm(m, rm, lines) for k, m in matchers.items()},
                {"dense": travel_errors_mm(matchers["dense"], rm, lines, prior_off_m=0.15)})
    runs = [fixed_tilt_run(t, BENCH_MOVING_S, 3 + seed, att_deg) for t in BENCH_TILTS_DEG]
    per = [bench_travel_errors_mm(matchers, r) for r in runs]
    off = [bench_travel_errors_mm(dense, r, prior_off_m=0.15)["dense"] for r in runs]
    exact = [bench_travel_errors_mm(dense, r, refmap=terrain_map(r))["dense"] for r in runs]
    return ({k: np.concatenate([p[k] for p in per]) for k in matchers},
            {"dense": np.concatenate(off), "terrain_map": np.concatenate(exact)})


def compute(n_terrains: int = 10, n_lines: int = 20, att_deg: float = 1.0, source: str = "bench") -> dict:
    """Mean and std of the travel error per method and feature count; dense accuracy with a 15 cm prior."""
    if source not in SOURCES:
        raise ConfigError(f"fig15 source={source!r}: valid: {list(SOURCES)}")
    matchers = _matchers(att_deg)
    runs = [_terrain_errors(seed, n_lines, att_deg, source, matchers) for seed in range(n_terrains)]
    all_e = {k: np.concatenate([r[0][k] for r in runs]) for k in matchers}
    b, b_off = all_e["dense"], np.concatenate([r[1]["dense"] for r in runs])
    fig = {k: {str(n): stats(all_e[(k, n)]) for n in FEATURE_COUNTS} for k in COMBOS}
    fig["dense"] = {str(n): stats(b) for n in FEATURE_COUNTS}
    common = np.logical_and.reduce([np.isfinite(all_e[(k, 10)]) for k in COMBOS])
    fig_common = {k: stats(np.where(common, all_e[(k, 10)], np.nan)) for k in COMBOS}
    fig_common["dense"] = stats(np.where(common, b, np.nan))
    summary = {"rmse_mm": _rmse(b), "rmse_prior_15cm_mm": _rmse(b_off),
               "within_10mm_prior_15cm": within_10mm(b_off),
               "invalid": int(np.isnan(b).sum() + np.isnan(b_off).sum())}
    if source == "bench":
        summary["terrain_map"] = _map_share(b, np.concatenate([r[1]["terrain_map"] for r in runs]))
    rmse10 = {k: _rmse(all_e[(k, 10)]) for k in COMBOS}
    invalid = {k: {str(n): int(np.isnan(all_e[(k, n)]).sum()) for n in FEATURE_COUNTS} for k in COMBOS}
    return {"fig15": fig, "common_10_features": fig_common, "common_lines": int(common.sum()),
            "dense_summary": summary, "rmse_10_features_mm": rmse10, "invalid_lines": invalid,
            "checks": _checks(fig, summary, rmse10, fig_common), "source": source,
            "terrains": n_terrains, "lines": int(b.size), "attitude_error_deg": att_deg,
            "range_noise_m": RANGE_NOISE_M if source == "synthetic" else None,
            "metric": "mean of |d_est - d_true| and std of d_est - d_true per line, mm"}


def _map_share(sweep: np.ndarray, exact: np.ndarray) -> dict:
    """Dense with the standing sweep's map against dense with the terrain itself as the map, same lines."""
    both = np.isfinite(sweep) & np.isfinite(exact)
    return {"rmse_mm": _rmse(exact), "within_10mm": within_10mm(exact),
            "invalid": int(np.isnan(exact).sum()), "lines_both_valid": int(both.sum()),
            "rmse_both_valid_sweep_map_mm": _rmse(sweep[both]),
            "rmse_both_valid_terrain_map_mm": _rmse(exact[both])}



def _rmse(e: np.ndarray) -> float:
    """RMSE of the finite errors."""
    return round(float(np.sqrt(np.nanmean(e**2))), 3)


def _checks(fig: dict, summary: dict, rmse10: dict, common: dict) -> dict[str, bool]:
    """The paper's character and the project's targets, each a measured comparison."""
    m = {k: {n: np.inf if v[str(n)][0] is None else v[str(n)][0] for n in FEATURE_COUNTS}
         for k, v in fig.items()}
    c = {k: np.inf if v[0] is None else v[0] for k, v in common.items()}
    return {
        "M2 beats M1 with F1 on the common lines (10 features)": bool(c["F1M2"] < c["F1M1"]),
        "M2 beats M1 with F2 on the common lines (10 features)": bool(c["F2M2"] < c["F2M1"]),
        "M2 beats M1 with F1 (10 features)": bool(m["F1M2"][10] < m["F1M1"][10]),
        "M2 beats M1 with F2 (10 features)": bool(m["F2M2"][10] < m["F2M1"][10]),
        "more features help F1M2 (2 -> 10)": bool(m["F1M2"][10] < m["F1M2"][2]),
        "little gain from 10 to 20 (F1M2)": bool(abs(m["F1M2"][2] - m["F1M2"][10])
                                                 > abs(m["F1M2"][10] - m["F1M2"][20])),
        "dense beats F1M2 (10 features)": bool(m["dense"][10] < m["F1M2"][10]
                                              and summary["rmse_mm"] < rmse10["F1M2"]),
        "dense RMSE <= 5 mm": bool(summary["rmse_mm"] <= 5.0),
        "dense >= 99 % within 10 mm with a 15 cm prior error": bool(
            summary["within_10mm_prior_15cm"] >= 0.99),
    }


def write_plot(result: dict, path: Path) -> Path:
    """Mean travel error against the number of features, one curve per method (offscreen PNG)."""
    from scenarios.reproduce.plots import export_png, offscreen_pyqtgraph

    pg = offscreen_pyqtgraph()
    w = pg.PlotWidget(title=f"Figure 15: travel error per line ({result['source']})")
    w.addLegend()
    colours = {"F1M1": "r", "F1M2": "b", "F1M2z": (0, 160, 255), "F2M1": (230, 140, 0), "F2M2": "g",
               "F2M2z": (0, 200, 120), "dense": "k"}
    for k, c in colours.items():
        y = [np.nan if (v := result["fig15"][k][str(n)][0]) is None else v for n in FEATURE_COUNTS]
        w.plot(list(FEATURE_COUNTS), y, pen=pg.mkPen(c, width=2), symbol="o", symbolBrush=c, name=k)
    w.setLabel("bottom", "number of feature points")
    w.setLabel("left", "mean |travel error| (mm)")
    return export_png(w, path)


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce fig15 [--seeds N] [--out DIR]`` (args.source: bench|synthetic); JSON."""
    result = compute(n_terrains=seeds_of(args, 10), source=getattr(args, "source", None) or "bench")
    rows = [[k, *(stats_cell(v[str(n)]) for n in FEATURE_COUNTS), stats_cell(result["common_10_features"][k])]
            for k, v in result["fig15"].items()]
    print_block(f"Figure 15 ({result['source']}): travel error (mm), mean |e| +- std",
                format_table(["method", *map(str, FEATURE_COUNTS), "10 common"], rows))
    print_checks(result["checks"])
    result["passed"] = checks_passed(result["checks"])
    out = out_dir_of(args)
    if out is not None:
        result["outputs"] = {"plot": str(write_plot(result, Path(out) / "fig15.png"))}
    return result
