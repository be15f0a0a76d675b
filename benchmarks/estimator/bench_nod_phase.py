"""Where the per-line travel error that follows the tilt nod comes from, on no-slip nodding drives. JSON.

Each terrain seed runs ``slip_constant`` in direct mode with no slip (the nod between 35 and 50 deg of
every slip scenario, 2 cm/s) at an LRF preset, and measures against the simulator's truth:

- ``geometry``: each line's points as the estimator computes them (its tilt at each step, its attitude at
  the line's middle, the mount geometry) against the bench's true hit points (mm: the mean offset in Y and
  Z of each line, RMS over the lines, and the largest |tilt error| at any step): the time alignment of the
  tilt and the attitude and the mount geometry, with no matcher or map involved;
- ``lines``: every moving line matched from the true previous position (scenarios.judging.line_travel), its
  position error (mm) against the standing sweep's map (``standing``, the onboard's) and against the true
  terrain mesh sampled every 5 mm (``exact``: a perfect map), with the matcher's 9-point line smoothing and
  without it (``/1``); per variant the std, the mean for rising and falling tilt (an error of the time
  alignment flips with the tilt's direction), and the share of the variance explained by the tilt (0.5 deg
  bins) and by the ground the line's centre beam falls on (1 cm bins of the ground's Y);
- ``windows``: the lines' own slip over every 2 s window (least squares of the position on the true travel)
  less the truth, by the phase of the window's start in the 4.3 s nod, weighted by 1 / (sigma^2 + 1.5 mm^2)
  as the filter's consistency window weighs them, and unweighted.

``geometry`` carries the sensor's own errors (range noise, attitude error): ``--noise-mm 0``
``--no-attitude-error`` leaves only the time alignment and the mount geometry.

    .venv/bin/python benchmarks/estimator/bench_nod_phase.py --seeds 3 8 [--preset datasheet] [--noise-mm 0]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np

from estimator.protocols.samples import LRF_FRONT_STEP, LRF_ROTATION_S, LRF_STEPS_PER_REV

WINDOW_S = 2.0
SETTLE_S = 3.0
FLOOR_M = 0.0015
PHASES = 10
MID_STEP_S = LRF_FRONT_STEP * LRF_ROTATION_S / LRF_STEPS_PER_REV
"""The middle step's offset in a line (the estimator's pose and attitude are taken there)."""


def drive(seed: int, preset: str, noise_mm: float | None, attitude: bool) -> dict:
    """One no-slip nodding drive: standing and moving LineResults, the truth channels and the terrain."""
    from scenarios.format.loader import load_scenario
    from scenarios.format.schema import AttitudeErrorConfig, SlipConfig
    from scenarios.judging.judge import split_phases
    from scenarios.runners.direct import simulate_run

    scn = load_scenario("slip_constant", mode="direct").with_overrides(seed=seed)
    lrf = dataclasses.replace(scn.lrf, preset=preset,
                              **({} if noise_mm is None else {"noise_mm": noise_mm}))
    changes = {"slip": SlipConfig(()), "lrf": lrf}
    if not attitude:
        changes["attitude_error"] = AttitudeErrorConfig()
    run = simulate_run(dataclasses.replace(scn, **changes))
    try:
        world = run.bench.world
        ref, moving = split_phases(run.results, run.bench.timeline)
        return {"ref": ref, "moving": moving, "rover": world.truth.channel("rover"),
                "lrf": world.truth.channel("lrf"), "terrain": world.terrain}
    finally:
        run.bench.close()


def geometry(d: dict) -> dict:
    """The estimator's points of every line against the true hit points (mm) and its tilt error (deg)."""
    lrf, rover = d["lrf"], d["rover"]
    index = {round(float(t), 3): i for i, t in enumerate(lrf["t"])}
    yaw0 = float(rover["yaw"][0])
    c, s = math.cos(-yaw0), math.sin(-yaw0)
    dy, dz, tilt_err = [], [], []
    for r in d["ref"] + d["moving"]:
        i = index.get(round(r.t_s, 3))
        if i is None or not len(r.steps):
            continue
        pos = np.array([np.interp(r.t_s + MID_STEP_S, rover["t"], rover[k]) for k in ("x", "y", "z")])
        rel = lrf["hit_points_world"][i][r.steps] - pos
        rel = np.c_[c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1], rel[:, 2]]
        delta = r.local_compensated - rel
        fin = np.isfinite(delta).all(axis=1)
        if fin.any():
            dy.append(delta[fin, 1].mean())
            dz.append(delta[fin, 2].mean())
        tilt_err.append(abs(math.degrees(r.tilt_rad) - float(np.mean(lrf["tilt_deg"][i][r.steps]))))
    rms = lambda v: round(1e3 * float(np.sqrt(np.mean(np.square(v)))), 3)  # noqa: E731
    return {"lines": len(dy), "y_rms_of_line_means_mm": rms(dy), "z_rms_of_line_means_mm": rms(dz),
            "mean_tilt_max_error_deg": round(float(np.max(tilt_err)), 4)}


def tri_height(ter, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The terrain mesh's height (its two triangles a cell, bench/terrain/heightfield.py grid_triangles)."""
    fx, fy = (x - ter.xs[0]) / ter.resolution_m, (y - ter.ys[0]) / ter.resolution_m
    ix = np.clip(np.floor(fx).astype(int), 0, len(ter.xs) - 2)
    iy = np.clip(np.floor(fy).astype(int), 0, len(ter.ys) - 2)
    tx, ty, z = fx - ix, fy - iy, ter.z
    za, zb, zc, zd = z[iy, ix], z[iy, ix + 1], z[iy + 1, ix + 1], z[iy + 1, ix]
    return np.where(tx >= ty, za + tx * (zb - za) + ty * (zc - zb), za + ty * (zd - za) + tx * (zc - zd))


def exact_map(d: dict, step_m: float = 0.005, reach_m: float = 4.0):
    """The true terrain mesh ahead of the standing rover as a reference map (its frame), 5 mm apart."""
    from estimator.slip.reference.refmap import ReferenceMap, RefMapConfig
    from scenarios.judging.line_travel import standing_base

    base = standing_base(d["ref"], d["rover"])
    xs = np.arange(-2.5, 2.5, step_m) + base["x"]
    lines = [np.c_[xs - base["x"], np.full(xs.size, y - base["y"]),
                   tri_height(d["terrain"], xs, np.full(xs.size, y)) - base["z"]]
             for y in np.arange(base["y"] - 0.3, base["y"] + reach_m, step_m)]
    cfg = RefMapConfig(cell_m=step_m, smooth_points=1, occlusion_gap_ratio=0, grid_smooth_m=(0.0, 0.0),
                       max_gap_y_m=2.5 * step_m, limit_m=reach_m + 1.0, profile_crossings=0)
    return ReferenceMap.from_lines(lines, cfg)


def match_lines(d: dict) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """(time, tilt, true Y, ground Y) per moving line; per variant its position errors (mm) and sigmas (m)."""
    from estimator.slip.matchers.dense import DenseConfig
    from estimator.slip.matching import get_matcher
    from estimator.slip.travel import TravelConfig, reference_map
    from scenarios.judging.line_travel import line_cases

    maps = {"standing": reference_map(d["ref"], TravelConfig())[0], "exact": exact_map(d)}
    matchers = {"": get_matcher("dense"),
                "/1": get_matcher("dense", DenseConfig(smooth_points=1, degenerate_sigma_m=1.0))}
    meta, errs = [], {m + k: ([], []) for m in maps for k in matchers}
    for (line, prior, _, y_true), cur in zip(line_cases(d["ref"], d["moving"], d["rover"]), d["moving"][1:],
                                             strict=True):
        tilt = math.degrees(cur.tilt_rad)
        meta.append((cur.t_s, tilt, y_true, y_true + 1.48 * math.tan(cur.tilt_rad)))
        for mk, refmap in maps.items():
            for sk, matcher in matchers.items():
                est = matcher.match(line, refmap, prior)
                errs[mk + sk][0].append(1e3 * (est.y_m - y_true) if est.valid else math.nan)
                errs[mk + sk][1].append(est.sigma_m)
    return np.array(meta), {k: (np.array(e), np.array(s)) for k, (e, s) in errs.items()}


def explained(e: np.ndarray, key: np.ndarray, width: float) -> float:
    """Share of the variance of e explained by the mean of e in bins of key (bins of 3 lines or more)."""
    bins = np.floor(key / width).astype(int)
    fit = np.full(e.shape, np.nan)
    for b in np.unique(bins):
        m = bins == b
        if m.sum() >= 3:
            fit[m] = e[m].mean()
    g = np.isfinite(fit)
    return round(float(1.0 - np.var(e[g] - fit[g]) / np.var(e[g])), 3)


def line_stats(meta: np.ndarray, e: np.ndarray) -> dict:
    """Std, mean by tilt direction and the variance explained by the tilt and by the ground."""
    t, tilt = meta[:, 0], meta[:, 1]
    rate = np.gradient(tilt, t)
    m = (t >= t[0] + SETTLE_S) & np.isfinite(e)
    e0 = e - e[m].mean()
    return {"lines": int(m.sum()), "std_mm": round(float(e0[m].std()), 2),
            "rising_mean_mm": round(float(e0[m & (rate > 1)].mean()), 2),
            "falling_mean_mm": round(float(e0[m & (rate < -1)].mean()), 2),
            "explained_by_tilt": explained(e0[m], tilt[m], 0.5),
            "explained_by_ground": explained(e0[m], meta[m, 3], 0.01)}


def windows(meta: np.ndarray, e: np.ndarray, sigma: np.ndarray, weighted: bool) -> list[tuple[float, float]]:
    """(nod phase of the start, slip error) of every 2 s window of lines after the settle time."""
    t, tilt, y = meta[:, 0], meta[:, 1], meta[:, 2]
    low = t[1:-1][(tilt[1:-1] < tilt[:-2]) & (tilt[1:-1] <= tilt[2:])]
    period, t0 = float(np.median(np.diff(low))), float(low[0])
    out = []
    for a in t[t >= t[0] + SETTLE_S]:
        m = (t >= a) & (t < a + WINDOW_S) & np.isfinite(e)
        if t[-1] < a + WINDOW_S or m.sum() < 20:
            continue
        w = 1.0 / np.sqrt(sigma[m] ** 2 + FLOOR_M**2) if weighted else np.ones(m.sum())
        mat = np.stack([np.ones(m.sum()), y[m]], 1) * w[:, None]
        slope = np.linalg.lstsq(mat, 1e-3 * e[m] * w, rcond=None)[0][1]
        out.append((((a - t0) / period) % 1.0, float(slope)))
    return out


def by_phase(pairs: list[tuple[float, float]]) -> dict:
    """Mean slip error of the windows starting in each tenth of the nod, and the RMS of all."""
    ph = np.array(pairs).reshape(-1, 2)
    bins = [ph[(ph[:, 0] >= k / PHASES) & (ph[:, 0] < (k + 1) / PHASES), 1] for k in range(PHASES)]
    means = [round(float(b.mean()), 3) if b.size else None for b in bins]
    rms = round(float(np.sqrt(np.mean(ph[:, 1] ** 2))), 3) if ph.size else None
    return {"mean_by_tenth": means, "rms": rms}


def main() -> None:
    """Run the seeds one after the other and print the measurements as JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", nargs="+", type=int, default=[3, 8])
    ap.add_argument("--preset", default="ideal", choices=["ideal", "datasheet"])
    ap.add_argument("--noise-mm", type=float, default=None, help="the ideal preset's noise (default: 3 mm)")
    ap.add_argument("--no-attitude-error", action="store_true", help="the attitude sensor without error")
    a = ap.parse_args()
    runs, pooled = [], {}
    for seed in a.seeds:
        d = drive(seed, a.preset, a.noise_mm, not a.no_attitude_error)
        meta, errs = match_lines(d)
        run = {"seed": seed, "geometry": geometry(d), "lines": {}, "windows": {}}
        for k, (e, s) in errs.items():
            run["lines"][k] = line_stats(meta, e)
            for weighted in (True, False):
                key = f"{k} {'weighted' if weighted else 'unweighted'}"
                pairs = windows(meta, -e, s, weighted)  # the slope of -error on the travel: the slip error
                run["windows"][key] = by_phase(pairs)
                pooled.setdefault(key, []).extend(pairs)
        runs.append(run)
    print(json.dumps({"benchmark": "nod_phase", "preset": a.preset, "noise_mm": a.noise_mm,
                      "attitude_error": not a.no_attitude_error, "runs": runs,
                      "pooled_windows": {k: by_phase(v) for k, v in pooled.items()}}, indent=1))


if __name__ == "__main__":
    main()
