"""Per-line matching time (F-1 + M-2, dense); with --accuracy, errors on 10 terrains; with --bench, dense on
the PyBullet bench's Figure 15 set-up (held tilts 40/50/60 deg, +-1 deg per line). Prints JSON."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from bench.sensors.lrf_model import PRESETS
from estimator.slip.matchers.paper import FeatureMatchConfig
from estimator.slip.matching import get_matcher
from estimator.slip.travel import TravelConfig, reference_map
from scenarios.judging.line_travel import line_cases
from scenarios.reproduce.common import one_core, within_10mm
from scenarios.reproduce.fig15 import BENCH_MOVING_S, BENCH_TILTS_DEG
from scenarios.reproduce.slip_common import fixed_tilt_run
from scenarios.runners.synthetic_lines import matched_lines


def run(n_terrains: int, n_lines: int, noise_m: float, att_deg: float, prior_off_m: float) -> dict:
    """Match n_lines random lines on each terrain with every method; times in ms (wall and the thread's CPU
    time, which other jobs on the core do not inflate), errors in mm."""
    methods = {
        "F1+M1": get_matcher("M1", FeatureMatchConfig(n_features=10)),
        "F1+M2": get_matcher("M2", FeatureMatchConfig(n_features=10)),
        "F1+M2z": get_matcher("M2z", FeatureMatchConfig(n_features=10)),
        "F2+M2": get_matcher("M2", FeatureMatchConfig(n_features=10, features="F2")),
        "dense": get_matcher("dense"),
    }
    times = {k: [] for k in methods}
    cpu = {k: [] for k in methods}
    errs = {k: [] for k in methods}
    for seed in range(n_terrains):
        rm, lines = matched_lines(100 + seed, seed, n_lines, 0.002, noise_m, att_deg, prior_off_m)
        for line, prior, true_y in lines:
            for k, m in methods.items():
                t0, c0 = time.perf_counter(), time.thread_time()
                e = m.match(line, rm, prior)
                times[k].append(1e3 * (time.perf_counter() - t0))
                cpu[k].append(1e3 * (time.thread_time() - c0))
                errs[k].append(1e3 * (e.y_m - true_y) if e.valid else np.nan)
    out = {}
    for k in methods:
        tm, er, cp = np.array(times[k]), np.array(errs[k]), np.array(cpu[k])
        out[k] = {
            "median_ms": round(float(np.median(tm)), 3),
            "p99_ms": round(float(np.percentile(tm, 99)), 3),
            "median_cpu_ms": round(float(np.median(cp)), 3),
            "p99_cpu_ms": round(float(np.percentile(cp, 99)), 3),
            "rmse_mm": round(float(np.sqrt(np.nanmean(er**2))), 2),
            "within_10mm": within_10mm(er),
            "invalid": int(np.isnan(er).sum()),
        }
    return out


def _bench_rows(run, matcher, prior_off_m: float) -> list[dict]:
    """Per moving line: travel error (mm), time (ms), reported sigma, attitude errors before/after (deg)."""
    rm = reference_map(run.ref, TravelConfig())[0]
    rover = run.rover
    out = []
    for line, prior, d_true, _ in line_cases(run.ref, run.moving, rover, prior_off_m):
        t0 = time.perf_counter()
        est = matcher.match(line, rm, prior)
        ms = 1e3 * (time.perf_counter() - t0)
        tc = line.t_s + 0.025
        att = np.degrees([line.pitch_rad - np.interp(tc, rover["t"], rover["pitch"]),
                          line.roll_rad - np.interp(tc, rover["t"], rover["roll"])])
        fit = est.attitude
        refined = att + np.degrees([fit.pitch_rad, fit.roll_rad]) if fit is not None else [np.nan] * 2
        out.append({"err": 1e3 * (est.d_m - d_true) if est.valid else np.nan, "ms": ms,
                    "sigma": 1e3 * est.sigma_m, "tilt": round(float(np.degrees(line.tilt_rad))),
                    "att": att, "refined": refined})
    return out


def _summary(rows: list[dict]) -> dict:
    """RMSE, p95 of |error|, share within 10 mm, invalid lines, time per line."""
    e = np.array([r["err"] for r in rows])
    ms = np.array([r["ms"] for r in rows])
    fin = e[np.isfinite(e)]
    return {"lines": int(e.size), "rmse_mm": round(float(np.sqrt(np.mean(fin**2))), 2),
            "p95_mm": round(float(np.percentile(np.abs(fin), 95)), 2), "within_10mm": within_10mm(e),
            "invalid": int(np.isnan(e).sum()), "median_ms": round(float(np.median(ms)), 3),
            "p99_ms": round(float(np.percentile(ms, 99)), 3)}


def run_bench(seed0: int, n_terrains: int, att_deg: float, preset: str = "ideal") -> dict:
    """Dense on the bench Figure 15 set-up: truth prior and 15 cm off; split by tilt; attitude residuals."""
    dense = get_matcher("dense")
    rows: dict[str, list[dict]] = {"prior": [], "prior_15cm": []}
    for seed in range(seed0, seed0 + n_terrains):
        for tilt in BENCH_TILTS_DEG:
            run = fixed_tilt_run(tilt, BENCH_MOVING_S, 3 + seed, att_deg, preset)
            rows["prior"] += _bench_rows(run, dense, 0.0)
            rows["prior_15cm"] += _bench_rows(run, dense, 0.15)
    out = {k: _summary(v) for k, v in rows.items()}
    base = rows["prior"]
    out["by_tilt"] = {str(t): _summary([r for r in base if r["tilt"] == t])
                      for t in map(round, BENCH_TILTS_DEG)}
    ok = [r for r in base if np.isfinite(r["err"])]
    sensor, refined = (np.array([r[k] for r in ok]) for k in ("att", "refined"))
    out["attitude_rms_deg"] = {"sensor_pitch_roll": np.round(np.sqrt(np.nanmean(sensor**2, 0)), 3).tolist(),
                               "fitted_pitch_roll": np.round(np.sqrt(np.nanmean(refined**2, 0)), 3).tolist()}
    sig = np.array([r["sigma"] for r in ok])
    out["reported_sigma_mm"] = {"median": round(float(np.median(sig)), 2),
                                "median_abs_error_over_sigma": round(float(np.median(
                                    np.abs([r["err"] for r in ok]) / sig)), 3)}
    return out


def main() -> None:
    """Parse options, pin to one core, print the JSON result."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--accuracy", action="store_true", help="10 terrains x 100 lines instead of 2 x 50")
    ap.add_argument("--noise-m", type=float, default=0.002)
    ap.add_argument("--attitude-deg", type=float, default=1.0)
    ap.add_argument("--prior-off-m", type=float, default=0.15)
    ap.add_argument("--bench", action="store_true", help="dense on the PyBullet bench's Figure 15 set-up")
    ap.add_argument("--seeds", type=int, default=10, help="--bench: terrain seeds (seed0 .. seed0 + N - 1)")
    ap.add_argument("--seed0", type=int, default=0, help="--bench: first terrain seed (fig15 uses 0..9)")
    ap.add_argument("--preset", choices=PRESETS, default="ideal",
                    help="--bench: the LRF's error preset (ideal: the Figure 15 set-up's 3 mm)")
    a = ap.parse_args()
    if a.bench:
        if a.seeds < 1 or a.seed0 < 0:
            ap.error(f"--seeds must be >= 1 and --seed0 >= 0 (got {a.seeds}, {a.seed0})")
        with one_core():
            res = run_bench(a.seed0, a.seeds, a.attitude_deg, a.preset)
        cfg = {"source": "bench", "terrain_seeds": [a.seed0, a.seed0 + a.seeds - 1],
               "tilts_deg": BENCH_TILTS_DEG, "attitude_error_deg": a.attitude_deg, "lrf_preset": a.preset}
        print(json.dumps({"benchmark": "matching_bench", "config": cfg, "results": res}, indent=1))
        return
    n_t, n_l = (10, 100) if a.accuracy else (2, 50)
    with one_core():
        res = run(n_t, n_l, a.noise_m, a.attitude_deg, a.prior_off_m)
    cfg = {
        "terrains": n_t,
        "lines_per_terrain": n_l,
        "range_noise_m": a.noise_m,
        "attitude_error_deg": a.attitude_deg,
        "prior_offset_m": a.prior_off_m,
    }
    print(json.dumps({"benchmark": "matching", "config": cfg, "results": res}, indent=1))


if __name__ == "__main__":
    main()
