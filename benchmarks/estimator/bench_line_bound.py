"""How well can one line tell its travel? The Cramer-Rao bound per line on the bench's Figure 15 set-up.

For each moving line the LRF range noise (``--noise-mm``, the scenarios' 3 mm, plus the 1 mm
quantisation of the SCIP ranges) moves each point along its ray. Projected on the residual of the
dense fit (z + dz - h(x, y + Y)), it is sigma_r |u_z - grad h . u| for the ray direction u. With the
true terrain's gradient at the line's points (the terrain grid as a map, ``terrain_map``), the Fisher
information of the fit's unknowns (Y, z, pitch, roll, yaw) gives the best sigma of Y an unbiased
estimator can reach from the line's own noise, with the matcher's 2 mm z prior and the sensor's
attitude spread (+-1 deg uniform: 0.58 deg) as priors: a perfect map, no map noise. Reported: the
bound's RMS and median per tilt, the share of lines within 10 mm it allows (the mean over lines of
P(|N(0, sigma_i)| < 10 mm)), and the dense matcher's RMSE and share against the standing sweep's map
on the same lines. ``--preset datasheet`` runs the bench with the LRF's datasheet errors, and each point's
range sigma is then the datasheet model's at its range and incidence on the true terrain
(bench/sensors/lrf_model.py; its run bias and mixed pixels are not counted). JSON.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
from scipy.stats import norm

from bench.sensors.lrf_datasheet import return_signal
from bench.sensors.lrf_model import PRESETS, error_model
from estimator.geometry.compensation import DEFAULT_GEOMETRY
from estimator.geometry.frames import level_from_rover
from estimator.slip.matchers.dense_fit import rotation
from estimator.slip.matching import get_matcher
from estimator.slip.travel import TravelConfig, reference_map
from scenarios.judging.line_travel import line_cases
from scenarios.reproduce.common import within_10mm
from scenarios.reproduce.fig15 import BENCH_MOVING_S, BENCH_TILTS_DEG
from scenarios.reproduce.slip_common import fixed_tilt_run, terrain_map

QUANTUM_M = 0.001
Z_PRIOR_M = 0.002


def ray_directions(result) -> np.ndarray:
    """Unit ray direction of each valid point of a LineResult, in the level frame."""
    psi = DEFAULT_GEOMETRY.pan_rad(result.steps)
    t = result.tilt_rad
    u = np.c_[-np.sin(psi), np.cos(psi) * np.sin(t), -np.cos(psi) * np.cos(t)]
    rot = level_from_rover(result.attitude.roll, result.attitude.pitch, result.pose.yaw)
    return u @ np.asarray(rot).T


def ranges_m(result) -> np.ndarray:
    """Range of each point of a LineResult from the LRF's pan centre (the rover frame's geometry)."""
    g, t = DEFAULT_GEOMETRY, result.tilt_rad
    psi = g.pan_rad(result.steps)
    u = np.c_[-np.sin(psi), np.cos(psi) * np.sin(t), -np.cos(psi) * np.cos(t)]
    centre = np.array([0.0, g.l_gap_m * math.sin(t), g.mount_height_m - g.l_gap_m * math.cos(t)])
    return ((np.asarray(result.local_uncompensated, dtype=float) - centre) * u).sum(axis=1)


def range_sigma_m(sigma_r_m: float, model, ranges_m: np.ndarray, uq: np.ndarray, hx: np.ndarray,
                  hy: np.ndarray) -> np.ndarray | float:
    """Each point's range sigma: ``sigma_r_m`` (ideal), or the datasheet model's at its range and
    incidence."""
    if model is None:
        return sigma_r_m
    cos_inc = np.abs(uq[:, 2] - hx * uq[:, 0] - hy * uq[:, 1]) / np.sqrt(1.0 + hx * hx + hy * hy)
    sigma_mm = model.sigma_mm(return_signal(model, ranges_m, cos_inc))
    return np.hypot(1e-3 * sigma_mm, QUANTUM_M / math.sqrt(12))


def bound_m(points, u, refmap, prior, theta, sigma_r_m: float, att_sd_rad: float, model=None,
            ranges_m: np.ndarray | None = None) -> float:
    """The CRB of Y (m) for one line at the solution theta (y, z, pitch, roll, yaw) on ``refmap``
    (with ``model``, the datasheet's range sigma at each point's range ``ranges_m``)."""
    rot = rotation(*theta[2:])
    q, uq = points @ rot.T, u @ rot.T
    h, hx, hy, inside = refmap.height_grad_raw(q[:, 0] + prior.x_m, q[:, 1] + theta[0])
    m = inside & np.isfinite(h)
    px, py, pz = q[m].T
    hx, hy = hx[m], hy[m]
    jac = np.stack([-hy, np.ones_like(hy), py + hy * pz, -px - hx * pz, hx * py - hy * px])
    sig = range_sigma_m(sigma_r_m, model, None if ranges_m is None else ranges_m[m], uq[m], hx, hy)
    s = sig * np.abs(uq[m, 2] - hx * uq[m, 0] - hy * uq[m, 1])
    fisher = (jac / s**2) @ jac.T + np.diag([0.0, Z_PRIOR_M**-2, *[att_sd_rad**-2] * 3])
    return math.sqrt(np.linalg.inv(fisher)[0, 0])


def run_lines(run, sigma_r_m: float, att_deg: float, model=None) -> list[dict]:
    """Per line: tilt, bound (mm), dense error against the standing map (mm, NaN: flagged)."""
    dense = get_matcher("dense")
    exact, standing = terrain_map(run), reference_map(run.ref, TravelConfig())[0]
    att_sd = math.radians(att_deg / math.sqrt(3)) if att_deg > 0 else math.radians(0.05)
    out = []
    for (line, prior, d_true, _), cur in zip(line_cases(run.ref, run.moving, run.rover), run.moving[1:],
                                             strict=True):
        pts = np.asarray(line.points)
        fin = np.isfinite(pts).all(axis=1)
        at_truth = dense.match(line, exact, prior)  # the solution on the true terrain: where to evaluate
        if not at_truth.valid:
            continue
        fit = at_truth.attitude
        theta = np.array([at_truth.y_m, at_truth.z_m, fit.pitch_rad, fit.roll_rad, fit.yaw_rad])
        ranges = ranges_m(cur)[fin] if model is not None else None
        crb = bound_m(pts[fin], ray_directions(cur)[fin], exact, prior, theta, sigma_r_m, att_sd, model,
                      ranges)
        est = dense.match(line, standing, prior)
        out.append({"tilt": round(math.degrees(line.tilt_rad)), "crb": 1e3 * crb,
                    "err": 1e3 * (est.d_m - d_true) if est.valid else math.nan})
    return out


def summary(rows: list[dict]) -> dict:
    """Bound RMS / median, the share within 10 mm it allows, and the matcher's RMSE and share."""
    crb, err = np.array([r["crb"] for r in rows]), np.array([r["err"] for r in rows])
    fin = err[np.isfinite(err)]
    return {"lines": len(rows), "bound_rms_mm": round(float(np.sqrt(np.mean(crb**2))), 2),
            "bound_median_mm": round(float(np.median(crb)), 2),
            "bound_within_10mm": round(float(np.mean(2 * norm.cdf(10.0 / crb) - 1)), 4),
            "dense_rmse_mm": round(float(np.sqrt(np.mean(fin**2))), 2), "dense_within_10mm": within_10mm(err)}


def main() -> None:
    """Parse options, run the bench set-up, print the JSON."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=10, help="terrain seeds (3 + 0 .. 3 + N - 1, as fig15)")
    ap.add_argument("--attitude-deg", type=float, default=1.0)
    ap.add_argument("--noise-mm", type=float, default=3.0, help="range noise the bound assumes (the bench's)")
    ap.add_argument("--preset", choices=PRESETS, default="ideal",
                    help="the LRF's error preset of the runs (datasheet: the bound uses its noise model)")
    a = ap.parse_args()
    if a.seeds < 1 or a.noise_mm <= 0:
        ap.error(f"--seeds must be >= 1 and --noise-mm > 0 (got {a.seeds}, {a.noise_mm})")
    sigma_r = math.hypot(a.noise_mm * 1e-3, QUANTUM_M / math.sqrt(12))
    model = error_model(a.preset)
    rows = [r for seed in range(a.seeds) for tilt in BENCH_TILTS_DEG
            for r in run_lines(fixed_tilt_run(tilt, BENCH_MOVING_S, 3 + seed, a.attitude_deg, a.preset),
                               sigma_r, a.attitude_deg, model)]
    res = {"all": summary(rows), **{str(round(t)): summary([r for r in rows if r["tilt"] == round(t)])
                                    for t in BENCH_TILTS_DEG}}
    cfg = {"terrain_seeds": [3, 3 + a.seeds - 1], "tilts_deg": BENCH_TILTS_DEG, "preset": a.preset,
           "noise_mm": a.noise_mm if model is None else "datasheet model",
           "attitude_error_deg": a.attitude_deg}
    print(json.dumps({"benchmark": "line_bound", "config": cfg, "results": res}, indent=1))


if __name__ == "__main__":
    main()
