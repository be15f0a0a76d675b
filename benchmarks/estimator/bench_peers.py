"""The project's dense matcher against small_gicp, KISS-ICP and Open3D point-to-plane ICP on the same lines.

The Figure 15 bench set-up (scenarios.reproduce.fig15, source bench): undulating terrain seeds 3..,
the standing sweep, then no-slip driving at held tilts of 40, 50 and 60 deg; with a +-1 deg attitude
sensor (per line) and without attitude error. Every method matches each moving line against the
standing sweep (the dense matcher its reference map, a peer the sweep's points) seeded from the same
previous estimate: the true previous position plus the commanded travel (``--prior-off-m`` moves the
previous position). Per method: per-line RMSE and p95 of |error|, the share of lines within 10 mm
(a line with no estimate counts as outside), and the median and p99 time per line on one core.
The error is (y_est - y_true) / cos(pitch), the travel error that fig15 reports. JSON.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

import numpy as np
from peers import PEERS, load_peers

from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.travel import TravelConfig, level_line, reference_map
from scenarios.judging.line_travel import line_cases
from scenarios.reproduce.common import one_core, within_10mm
from scenarios.reproduce.fig15 import BENCH_MOVING_S, BENCH_TILTS_DEG
from scenarios.reproduce.slip_common import fixed_tilt_run


def standing_cloud(ref: list, config: TravelConfig) -> tuple[np.ndarray, object]:
    """The standing sweep's points in the reference map's frame, and the dense matcher's map."""
    refmap, origin = reference_map(ref, config)
    att = None
    if config.average_standing:
        att = (float(np.mean([r.attitude.roll for r in ref])),
               float(np.mean([r.attitude.pitch for r in ref])))
    pts = np.concatenate([level_line(r, origin, att).points for r in ref])
    return pts[np.isfinite(pts).all(axis=1)], refmap


def seed_transform(prior: MatchPrior) -> np.ndarray:
    """The peers' initial guess: the prior position moved by the commanded travel, no rotation."""
    init = np.eye(4)
    init[:3, 3] = (prior.x_m, prior.y_m + prior.d_cmd_m, prior.z_m)
    return init


def _timed(fn, *args):
    """The call's result, its wall and process CPU time (ms); the CPU time holds under load."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, (1e3 * (time.perf_counter() - t0), 1e3 * (time.process_time() - c0))


def match_run(run, methods: dict, prior_off_m: float, out: dict) -> None:
    """Append every method's per-line error (mm) and time (ms) on one run to ``out``.

    Each method matches all the run's lines in its own pass (as a rover runs one matcher), so no
    method's time includes the cache misses that another method's data and code cause: matched
    line by line in turn, the dense matcher's CPU median rose by about half after Open3D's calls.
    """
    cloud, refmap = standing_cloud(run.ref, TravelConfig())
    for key, m in methods.items():
        if key != "dense":
            m.prepare(cloud)
    cases = list(line_cases(run.ref, run.moving, run.rover, prior_off_m))
    for key, m in methods.items():
        for line, prior, _, y_true in cases:
            cos = np.cos(line.pitch_rad)
            pts = line.points[np.isfinite(line.points).all(axis=1)]
            if key == "dense":
                est, ms = _timed(m.match, line, refmap, prior)
                err = 1e3 * (est.y_m - y_true) / cos if est.valid else np.nan
            else:
                T, ms = _timed(m.align, pts, seed_transform(prior))
                err = 1e3 * (T[1, 3] - y_true) / cos if T is not None and np.isfinite(T).all() else np.nan
            out[key]["err"].append(err)
            out[key]["ms"].append(ms[0])
            out[key]["cpu_ms"].append(ms[1])


def summary(err: list, ms: list, cpu_ms: list) -> dict:
    """Per-line accuracy and time (wall, and CPU of the process pinned to one core) of one method."""
    e, t, c = (np.asarray(v, dtype=float) for v in (err, ms, cpu_ms))
    fin = e[np.isfinite(e)]
    return {"rmse_mm": round(float(np.sqrt(np.mean(fin**2))), 3) if fin.size else None,
            "p95_abs_mm": round(float(np.percentile(np.abs(fin), 95)), 3) if fin.size else None,
            "within_10mm": within_10mm(e), "invalid": int(np.isnan(e).sum()), "lines": int(e.size),
            "median_ms": round(float(np.median(t)), 3), "p99_ms": round(float(np.percentile(t, 99)), 3),
            "cpu_median_ms": round(float(np.median(c)), 3),
            "cpu_p99_ms": round(float(np.percentile(c, 99)), 3)}


def run_case(att_deg: float, n_terrains: int, prior_off_m: float, peers: dict) -> dict:
    """Every method on the Figure 15 bench lines at one attitude-sensor bound."""
    methods = {"dense": get_matcher("dense"), **peers}
    out = {k: {"err": [], "ms": [], "cpu_ms": []} for k in methods}
    for seed, tilt in itertools.product(range(n_terrains), BENCH_TILTS_DEG):
        match_run(fixed_tilt_run(tilt, BENCH_MOVING_S, 3 + seed, att_deg), methods, prior_off_m, out)
    res = {k: {"method": getattr(methods[k], "name", k), **summary(v["err"], v["ms"], v["cpu_ms"])}
           for k, v in out.items()}
    return {"attitude_error_deg": att_deg, "methods": res, "dense_beats": _beats(res)}


def _beats(res: dict) -> dict:
    """Whether dense beats each peer on accuracy (RMSE, share within 10 mm) and on median and p99 CPU time."""
    d = res["dense"]
    out = {}
    for k, r in res.items():
        if k == "dense":
            continue
        acc = r["rmse_mm"] is None or (d["rmse_mm"] is not None and d["rmse_mm"] < r["rmse_mm"]
                                       and d["within_10mm"] >= r["within_10mm"])
        faster = d["cpu_median_ms"] < r["cpu_median_ms"] and d["cpu_p99_ms"] < r["cpu_p99_ms"]
        out[k] = {"accuracy": bool(acc), "time": bool(faster)}
    return out


def main() -> None:
    """Parse options, pin to one core, run both attitude cases and print the JSON."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--terrains", type=int, default=3, help="terrain seeds 3.. (fig15 uses 10)")
    ap.add_argument("--prior-off-m", type=float, default=0.0, help="previous-position error of the seed")
    ap.add_argument("--attitude-deg", type=float, nargs="+", default=[1.0, 0.0])
    ap.add_argument("--peers", nargs="*", default=list(PEERS), choices=list(PEERS))
    a = ap.parse_args()
    if a.terrains < 1:
        ap.error(f"--terrains {a.terrains}: must be at least 1")
    peers, missing = load_peers(a.peers)
    t0 = time.perf_counter()
    with one_core():
        cases = [run_case(att, a.terrains, a.prior_off_m, peers) for att in a.attitude_deg]
    print(json.dumps({"benchmark": "peers", "config": {**vars(a), "tilts_deg": BENCH_TILTS_DEG,
                                                       "moving_s": BENCH_MOVING_S},
                      "unavailable": missing, "cases": cases, "wall_s": round(time.perf_counter() - t0, 1)},
                     indent=1))


if __name__ == "__main__":
    main()
