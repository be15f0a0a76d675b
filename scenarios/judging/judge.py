"""Judge a run: the onboard results against the simulator's truth (shared by every runner).

Metrics (mm unless named otherwise):
- ``compensated_mesh_error_mm`` / ``uncompensated_mesh_error_mm``: the paper's section 4.2
  measure, mean |Z - Z'(X, Y)| of the moving rover's points against a Delaunay mesh of the
  standing rover's (compensated) scan, over the paper's region.
- ``compensated_truth_error_mm``: equation 2 of every compensated moving point against the
  true hit point of its ray (from the truth log), in the same start-level frame.
- attitude ranges (truth) during the moving part, lines expected / processed / lost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimator.errors import NoEstimate
from estimator.geometry.compensation import level_points
from estimator.geometry.frames import level_from_rover
from estimator.geometry.region import PAPER_REGION, Region
from estimator.mapping.pipeline import LineResult
from scenarios.format.timeline import Timeline
from scenarios.judging.accuracy import MeshReference, point_error


@dataclass
class Judged:
    """Metrics of a run and the arrays worth saving."""

    metrics: dict
    arrays: dict


def split_phases(results: list[LineResult], tl: Timeline) -> tuple[list[LineResult], list[LineResult]]:
    """The standing reference lines and the moving lines."""
    ref = [r for r in results if tl.phase(r.t_s) == "reference"]
    moving = [r for r in results if tl.phase(r.t_s) == "moving"]
    return ref, moving


def standing_points(ref: list[LineResult], average: bool = True) -> np.ndarray:
    """Compensated points of the standing scan; with ``average`` one mean attitude for all lines.

    The rover stands still during the reference sweep, so its attitude is constant: averaging the
    sensor over the whole sweep removes most of its random error from the reference.
    """
    if not ref:
        return np.empty((0, 3))
    if not average:
        return np.concatenate([r.points_compensated for r in ref])
    roll = float(np.mean([r.attitude.roll for r in ref]))
    pitch = float(np.mean([r.attitude.pitch for r in ref]))
    out = []
    for r in ref:
        offset = np.asarray(r.pose.position)
        out.append(level_points(r.local_uncompensated, roll, pitch, 0.0) + offset)
    return np.concatenate(out)


def mesh_metrics(reference: np.ndarray, moving: list[LineResult], region: Region) -> dict:
    """Mean absolute and std of the mesh errors, compensated and uncompensated."""
    out: dict = {}
    try:
        mesh = MeshReference.from_points(reference, region)
    except NoEstimate as exc:
        return {"mesh_error": str(exc)}
    for name, attr in (("compensated", "points_compensated"), ("uncompensated", "points_uncompensated")):
        pts = np.concatenate([getattr(r, attr) for r in moving]) if moving else np.empty((0, 3))
        errs = mesh.mesh_errors(pts, region).errors
        out[f"{name}_mesh_error_mm"] = float(np.mean(np.abs(errs)) * 1e3) if len(errs) else float("nan")
        out[f"{name}_mesh_error_std_mm"] = float(np.std(errs) * 1e3) if len(errs) else float("nan")
        out[f"{name}_mesh_points"] = len(errs)
    comp, unc = out.get("compensated_mesh_error_mm"), out.get("uncompensated_mesh_error_mm")
    out["compensated_over_uncompensated"] = comp / unc if unc else float("nan")
    return out


def start_level_from_world(truth: dict) -> tuple[np.ndarray, np.ndarray]:
    """(rotation, origin) taking world points to the start-level frame of the rover at t = 0."""
    yaw0 = float(truth["yaw"][0])
    origin = np.array([truth["x"][0], truth["y"][0], truth["z"][0]])
    return level_from_rover(0.0, 0.0, yaw0).T, origin


def truth_point_errors(moving: list[LineResult], lrf_truth: dict, rover_truth: dict,
                       region: Region) -> np.ndarray:
    """Equation 2 of each compensated moving point in the region against its ray's true hit point."""
    rot, origin = start_level_from_world(rover_truth)
    index = {round(float(t), 6): i for i, t in enumerate(lrf_truth["t"])}
    errs = []
    for r in moving:
        i = index.get(round(r.t_s, 6))
        if i is None:
            continue
        true = (lrf_truth["hit_points_world"][i][r.steps] - origin) @ rot.T
        est = r.points_compensated
        keep = region.contains(est) & np.isfinite(true).all(axis=1)
        errs.append(point_error(est[keep], true[keep]))
    return np.concatenate(errs) if errs else np.empty(0)


def attitude_ranges(rover_truth: dict, tl: Timeline) -> dict:
    """True pitch and roll ranges (deg) during the moving part."""
    t = rover_truth["t"]
    sel = (t >= tl.move_start_s) & (t <= tl.move_end_s)
    out = {}
    for name in ("pitch", "roll"):
        vals = np.degrees(rover_truth[name][sel]) if sel.any() else np.array([np.nan])
        out[f"{name}_min_deg"], out[f"{name}_max_deg"] = float(np.min(vals)), float(np.max(vals))
    return out


def judge(results: list[LineResult], truth, tl: Timeline, *, lines_emitted_moving: int,
          region: Region = PAPER_REGION, average_standing: bool = True) -> Judged:
    """All metrics of a run from the onboard line results and the truth log."""
    ref, moving = split_phases(results, tl)
    reference = standing_points(ref, average_standing)
    rover_truth, lrf_truth = truth.channel("rover"), truth.channel("lrf")
    metrics = {"reference_lines": len(ref), "moving_lines": len(moving),
               "lines_expected": lines_emitted_moving,
               "lines_lost": max(0, lines_emitted_moving - len(moving))}
    metrics.update(mesh_metrics(reference, moving, region))
    errs = truth_point_errors(moving, lrf_truth, rover_truth, region)
    metrics["compensated_truth_error_mm"] = float(np.mean(errs) * 1e3) if len(errs) else float("nan")
    metrics.update(attitude_ranges(rover_truth, tl))
    moving_pts = np.concatenate([r.points_compensated for r in moving]) if moving else np.empty((0, 3))
    arrays = {"reference_points": reference, "moving_points_compensated": moving_pts,
              "moving_points_uncompensated": np.concatenate([r.points_uncompensated for r in moving])
              if moving else np.empty((0, 3))}
    return Judged(metrics, arrays)


def lines_in_phase(lrf_truth_t: np.ndarray, tl: Timeline, phase: str = "moving") -> int:
    """How many lines the LRF model produced during a phase."""
    return int(sum(tl.phase(float(t)) == phase for t in lrf_truth_t))
