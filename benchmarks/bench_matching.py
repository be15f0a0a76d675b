"""Per-line matching time (F-1 + M-2, dense); with --accuracy, errors on 10 terrains. Prints JSON."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from estimator.slip.matchers.paper import FeatureMatchConfig
from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.refmap import ReferenceMap
from scenarios.reproduce.common import one_core, within_10mm
from scenarios.reproduce.synthetic_terrain import (
    AnalyticTerrain,
    Sensor,
    pose_on,
    reference_lines,
    scan_line,
    truth_offset,
)


def run(n_terrains: int, n_lines: int, noise_m: float, att_deg: float, prior_off_m: float) -> dict:
    """Match n_lines random lines on each terrain with every method; times in ms, errors in mm."""
    methods = {
        "F1+M1": get_matcher("M1", FeatureMatchConfig(n_features=10)),
        "F1+M2": get_matcher("M2", FeatureMatchConfig(n_features=10)),
        "F1+M2z": get_matcher("M2z", FeatureMatchConfig(n_features=10)),
        "F2+M2": get_matcher("M2", FeatureMatchConfig(n_features=10, features="F2")),
        "dense": get_matcher("dense"),
    }
    times = {k: [] for k in methods}
    errs = {k: [] for k in methods}
    for seed in range(n_terrains):
        ter = AnalyticTerrain.random(100 + seed)
        p0 = pose_on(ter, 0.0, 0.0)
        rng = np.random.default_rng(seed)
        rm = ReferenceMap.from_lines(reference_lines(ter, p0, rng, Sensor(noise_m)))
        for i in range(n_lines):
            pose = pose_on(ter, 0.0, 0.002 * i)
            line = scan_line(ter, pose, np.deg2rad(rng.uniform(40, 60)), rng, Sensor(noise_m, att_deg))
            tru = truth_offset(pose, p0)
            prior = MatchPrior(tru[1] - 0.002 + prior_off_m, 0.002, 0.0, tru[2])
            for k, m in methods.items():
                t0 = time.perf_counter()
                e = m.match(line, rm, prior)
                times[k].append(1e3 * (time.perf_counter() - t0))
                errs[k].append(1e3 * (e.y_m - tru[1]) if e.valid else np.nan)
    out = {}
    for k in methods:
        tm, er = np.array(times[k]), np.array(errs[k])
        out[k] = {
            "median_ms": round(float(np.median(tm)), 3),
            "p99_ms": round(float(np.percentile(tm, 99)), 3),
            "rmse_mm": round(float(np.sqrt(np.nanmean(er**2))), 2),
            "within_10mm": within_10mm(er),
            "invalid": int(np.isnan(er).sum()),
        }
    return out


def main() -> None:
    """Parse options, pin to one core, print the JSON result."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--accuracy", action="store_true", help="10 terrains x 100 lines instead of 2 x 50")
    ap.add_argument("--noise-m", type=float, default=0.002)
    ap.add_argument("--attitude-deg", type=float, default=1.0)
    ap.add_argument("--prior-off-m", type=float, default=0.15)
    a = ap.parse_args()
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
