"""Figure 5 of the paper (section 3.2): reconstruction of a moving rover without and with compensation.

The rover drives over undulating terrain (slopes up to +-5 deg, protrusions) at 2 cm/s without
slip while the LRF tilts from 30 to 60 deg at 7 deg/s; the attitude sensor is perfect. The
onboard pipeline (direct mode) gives every line's points with and without attitude compensation;
both are compared with the truth: equation 2 against each ray's true hit point, and Z against the
true terrain height at the point's (X, Y). Images: a top view and an oblique bird's-eye view.

The scenario lives here as text (not in the scenario library, whose listing other tests fix).
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from estimator.geometry.region import PAPER_REGION
from estimator.mapping.pipeline import LineResult
from scenarios.format.loader import loads_scenario
from scenarios.format.schema import Scenario
from scenarios.judging.accuracy import ErrorSummary, point_error
from scenarios.judging.judge import split_phases, start_level_from_world
from scenarios.reproduce.common import (
    checks_passed,
    format_table,
    out_dir_of,
    print_block,
    print_checks,
    seeds_of,
)
from scenarios.runners.direct import simulate

SCENARIO_TOML = """
[scenario]
name = "fig5_moving"
description = "Figure 5: moving over undulating terrain, tilt 30..60 deg at 7 deg/s, no sensor errors"
duration_s = 4.3
seed = 5
mode = "direct"

[terrain]
kind = "undulating"

[rover]
build = "four_wheel"
speed_m_s = 0.02

[tilt]
reference = "none"
plan = "sweep"
start_deg = 30.0
end_deg = 60.0
rate_deg_s = 7.0

[attitude_error]
mode = "none"

[lrf]
preset = "ideal"      # a perfect LRF too: the figure measures the compensation alone
noise_mm = 0.0

[estimator]
average_attitude = false
odometry = "body_forward"
"""
"""The moving run of section 3.2 (no standing reference sweep: the truth is the reference)."""
KINDS = ("uncompensated", "compensated")
COMPENSATED_MAX_MM = 10.0
UNCOMPENSATED_MIN_MM = 30.0


def fig5_scenario(seed: int | None = None) -> Scenario:
    """The Figure 5 scenario (optionally with another seed: another terrain)."""
    return loads_scenario(SCENARIO_TOML, "reproduce_fig5", seed=seed)


@dataclass
class Fig5Run:
    """Points of the moving run (start-level frame), their true hit points and the truth surface."""

    points: dict[str, np.ndarray]
    true_points: np.ndarray
    surface_z: dict[str, np.ndarray]
    grid: tuple[np.ndarray, np.ndarray, np.ndarray]
    attitude_deg: dict[str, list[float]]


def _true_hits(moving: list[LineResult], lrf_truth: dict, rot: np.ndarray, origin: np.ndarray) -> list:
    """True hit point (start-level frame) of every valid step of every moving line."""
    index = {round(float(t), 6): i for i, t in enumerate(lrf_truth["t"])}
    return [(lrf_truth["hit_points_world"][index[round(r.t_s, 6)]][r.steps] - origin) @ rot.T
            for r in moving]


def surface_height(terrain: object, level_xy: np.ndarray, rot: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """True terrain height (start-level Z) under start-level (X, Y) points."""
    level = np.column_stack([level_xy[:, :2], np.zeros(len(level_xy))])
    world = level @ rot + origin
    return terrain.height_at(world[:, 0], world[:, 1]) - origin[2]


def collect(scn: Scenario, grid_step_m: float = 0.05) -> Fig5Run:
    """Run the scenario in direct mode; keep the moving points whose true hit lies in the region."""
    bench, results, _ = simulate(scn)
    try:
        truth = bench.world.truth
        rover_truth = truth.channel("rover")
        _, moving = split_phases(results, bench.timeline)
        rot, origin = start_level_from_world(rover_truth)
        hits = _true_hits(moving, truth.channel("lrf"), rot, origin)
        true = np.concatenate(hits)
        keep = np.isfinite(true).all(axis=1) & PAPER_REGION.contains(np.nan_to_num(true, nan=1e9))
        points = {"compensated": np.concatenate([r.points_compensated for r in moving])[keep],
                  "uncompensated": np.concatenate([r.points_uncompensated for r in moving])[keep]}
        terrain = bench.world.terrain
        surface = {k: surface_height(terrain, v, rot, origin) for k, v in points.items()}
        gx = np.arange(PAPER_REGION.x_min, PAPER_REGION.x_max + 1e-9, grid_step_m)
        gy = np.arange(PAPER_REGION.y_min, PAPER_REGION.y_max + 1e-9, grid_step_m)
        X, Y = np.meshgrid(gx, gy)
        Z = surface_height(terrain, np.column_stack([X.ravel(), Y.ravel()]), rot, origin).reshape(X.shape)
        t = rover_truth["t"]
        sel = (t >= bench.timeline.move_start_s) & (t <= bench.timeline.move_end_s)
        att = {f"{a}_deg": [float(np.degrees(rover_truth[a][sel]).min()),
                            float(np.degrees(rover_truth[a][sel]).max())] for a in ("pitch", "roll")}
        return Fig5Run(points, true[keep], surface, (X, Y, Z), att)
    finally:
        bench.close()


def errors_of(run: Fig5Run) -> dict:
    """Equation 2 against the true hit points and Z - Z_true(X, Y), per kind, in mm."""
    out = {}
    for kind in KINDS:
        summary = ErrorSummary.of(point_error(run.points[kind], run.true_points)).as_mm()
        dz = run.points[kind][:, 2] - run.surface_z[kind]
        dz = dz[np.isfinite(dz)]
        summary["height_mean_abs_mm"] = float(np.mean(np.abs(dz)) * 1e3)
        summary["height_mean_signed_mm"] = float(np.mean(dz) * 1e3)
        out[kind] = summary
    return out


def _mean_dicts(items: list[dict]) -> dict:
    """Element-wise mean of dicts of dicts of numbers (counts summed)."""
    return {kind: {k: (int(sum(d[kind][k] for d in items)) if k == "n"
                       else float(np.mean([d[kind][k] for d in items]))) for k in items[0][kind]}
            for kind in items[0]}


def checks_of(fig5: dict) -> dict[str, bool]:
    """Compensated on the surface, uncompensated clearly displaced."""
    comp, unc = fig5["compensated"], fig5["uncompensated"]
    return {"compensated_lt_uncompensated": bool(comp["mean_mm"] < unc["mean_mm"]),
            "compensated_height_lt_uncompensated":
                bool(comp["height_mean_abs_mm"] < unc["height_mean_abs_mm"]),
            f"compensated_le_{COMPENSATED_MAX_MM:g}mm": bool(comp["mean_mm"] <= COMPENSATED_MAX_MM),
            f"uncompensated_ge_{UNCOMPENSATED_MIN_MM:g}mm": bool(unc["mean_mm"] >= UNCOMPENSATED_MIN_MM)}


def compute(seeds: int, duration_s: float | None = None) -> tuple[dict, Fig5Run]:
    """Run the scenario over the seeds (terrains); the result and the first run (for images)."""
    base = fig5_scenario()
    runs, per_seed = [], []
    for k in range(seeds):
        scn = base.with_overrides(seed=base.seed + k)
        if duration_s is not None:
            scn = dataclasses.replace(scn, duration_s=duration_s)
        run = collect(scn)
        runs.append(run)
        per_seed.append({**errors_of(run), "attitude": run.attitude_deg})
    fig5 = _mean_dicts([{k: p[k] for k in KINDS} for p in per_seed])
    checks = checks_of(fig5)
    result = {"fig5": fig5, "per_seed": per_seed, "seeds": [base.seed + k for k in range(seeds)],
              "paper": "Figure 5: without compensation the surface is clearly displaced; with it the "
                       "estimate lies on the true surface (no numbers given)",
              "checks": checks, "passed": checks_passed(checks)}
    return result, runs[0]


def table_text(result: dict) -> str:
    """Errors of both reconstructions."""
    keys = ("mean_mm", "std_mm", "max_mm", "height_mean_abs_mm", "height_mean_signed_mm", "n")
    rows = [[kind, *(r[k] for k in keys)] for kind, r in result["fig5"].items()]
    headers = ["case", "eq2_mean_mm", "eq2_std_mm", "eq2_max_mm", "|dZ|_mm", "dZ_mm", "points"]
    return format_table(headers, rows)


def write_images(run: Fig5Run, out_dir: Path) -> dict[str, str]:
    """Top view and bird's-eye view PNGs of both reconstructions over the true surface."""
    from scenarios.reproduce.plots import oblique, panels_png

    X, Y, Z = run.grid
    zr = (float(np.nanmin(Z)) - 0.05, float(np.nanmax(Z)) + 0.05)
    truth_xy = np.column_stack([X.ravel(), Y.ravel()])
    top = [{"title": "true surface", "xy": truth_xy, "z": Z.ravel()}]
    top += [{"title": f"{k} (Z colour)", "xy": run.points[k][:, :2], "z": run.points[k][:, 2]} for k in KINDS]
    paths = {"top": str(panels_png(out_dir / "fig5_top.png", "Figure 5, top view (colour: Z, m)", top, zr))}
    lines = [oblique(np.column_stack([X[i], Y[i], Z[i]])) for i in range(0, X.shape[0], 2)]
    lines += [oblique(np.column_stack([X[:, j], Y[:, j], Z[:, j]])) for j in range(0, X.shape[1], 2)]
    bird = [{"title": f"{k} over the true surface (grey)", "xy": oblique(run.points[k]),
             "z": run.points[k][:, 2], "lines": lines, "x_label": "oblique x (m)",
             "y_label": "oblique y (m, Z x3)"} for k in KINDS]
    paths["birdseye"] = str(panels_png(out_dir / "fig5_birdseye.png",
                                       "Figure 5, bird's-eye (oblique projection, heights x3)", bird, zr))
    return paths


def run(seeds: int, out_dir: Path | None, duration_s: float | None = None) -> dict:
    """Compute, print, draw and return the Figure 5 reproduction."""
    result, first = compute(seeds, duration_s)
    print_block(f"Figure 5 (direct mode, seeds {result['seeds']}; mm)", table_text(result))
    print_block("true attitude while moving (first seed)",
                f"pitch {first.attitude_deg['pitch_deg']} deg, roll {first.attitude_deg['roll_deg']} deg")
    print_checks(result["checks"])
    if out_dir is not None:
        result["outputs"] = write_images(first, out_dir)
    return result


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce fig5 [--seeds N] [--out DIR]`` (default 1 seed, images to out/fig5)."""
    return run(seeds_of(args, 1), out_dir_of(args, "out/fig5"))
