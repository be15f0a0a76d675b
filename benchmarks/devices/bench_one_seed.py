"""One seed, one verdict: a scenario run N times in HIL with one seed, and once in direct mode. Prints JSON.

Each run is the console script a user's CI calls (``CI=true rover-bench run NAME --out DIR``, the
scenario's own mode, then ``--mode direct``), one after another. Per scenario: each run's verdict,
the load average at its start, its wall time and its criteria's measured values; per metric the
spread of the HIL runs ((max - min) / |median|) and the worst difference from direct mode; per line
(the onboard's lines of each phase, numbered from the draws' origin: bench/hil/backends.py
DRAWS_ORIGIN_LINES) how many lines two runs share, how many only one has, and how far their paired
attitude errors (paired attitude less the true attitude at the line's middle) and tilts differ.

Run: .venv/bin/python benchmarks/devices/bench_one_seed.py [--scenarios ramp_pitch three_wheel_roll
slip_ramp] [--runs 5] [--seed N] [--speed X] [--out out/bench_one_seed] [--no-direct]
The machine is shared: the JSON carries the load average at each run's start.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bench.hil.backends import DRAWS_ORIGIN_LINES
from estimator.onboard.controller import SWEEPS
from estimator.onboard.results import load_line_results
from estimator.protocols.samples import LRF_ROTATION_S
from scenarios.format.loader import load_scenario
from scenarios.runners.direct import simulate_run
from scenarios.runners.hil import truth_stamp

CI_SUITE = ("ramp_pitch", "three_wheel_roll", "slip_ramp")
TIMING = frozenset({"wall_s", "real_time_factor", "sim_s", "speed", "max_lag_s", "physics_steps",
                    "loop_passes", "drive_start_s", "faults_origin_s", "achieved_speed", "lockstep_waits",
                    "lockstep_timeouts", "lockstep_unexpected_commands"})
"""Metrics of the host's timing or of where the run sits on the simulated clock: not the estimate."""
LAST_STEP_S = 760 * LRF_ROTATION_S * 0.25 / 360.0
"""Step 760's time after step 0 (a line is cast once the world has passed it)."""
CLI = Path(sys.executable).with_name("rover-bench")


def run_once(name: str, out: Path, mode: str | None, seed: int | None, speed: float | None = None) -> dict:
    """One ``rover-bench run``; its verdict, criteria, metrics and the host's load at its start."""
    cmd = [str(CLI), "run", name, "--out", str(out)]
    cmd += ["--speed", f"{speed:g}"] if speed is not None else []
    cmd += ["--mode", mode] if mode else []
    cmd += ["--seed", str(seed)] if seed is not None else []
    load = os.getloadavg()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env={**os.environ, "CI": "true", "QT_QPA_PLATFORM": "offscreen"},
                          capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    result = json.loads((out / "result.json").read_text()) if (out / "result.json").exists() else {}
    metrics = result.get("metrics") or {}
    return {"out": str(out), "mode": result.get("mode", mode), "exit": proc.returncode,
            "passed": result.get("passed"), "error": (result.get("error") or "")[:300],
            "load_1m": round(load[0], 2), "wall_s": round(wall, 1),
            "criteria": {c["metric"]: _num(c.get("value")) for c in result.get("criteria", [])},
            "failed": [c["metric"] for c in result.get("criteria", []) if not c.get("passed")],
            "metrics": {k: v for k, v in metrics.items()
                        if isinstance(v, int | float) and not isinstance(v, bool)},
            "lines_lost": metrics.get("lines_lost")}


def _num(value: object) -> float | None:
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else None


def origin_s(run: dict) -> float:
    """Device time of the draws' origin line: a HIL run's next line at a multiple of 0.1 s after the
    onboard's first command (its ``faults_origin_s``), a direct run's start."""
    t_c = run["metrics"].get("faults_origin_s")
    if run["mode"] != "hil" or t_c is None or not math.isfinite(t_c):
        return 0.0
    n = math.floor((t_c - LAST_STEP_S) / LRF_ROTATION_S + 1e-9) + 1
    while LRF_ROTATION_S * n + LAST_STEP_S <= t_c + 1e-9:
        n += 1
    n += (-n) % DRAWS_ORIGIN_LINES
    return n * LRF_ROTATION_S


def line_table(run: dict) -> dict[tuple[str, int], tuple[float, float, float]]:
    """(phase, line number from the origin) -> (roll error, pitch error, tilt) in deg of a HIL run's lines."""
    out = Path(run["out"])
    truth = dict(np.load(out / "truth.npz", allow_pickle=True))
    lrf_t = np.asarray(truth["lrf/t"], dtype=float)
    phases = {}
    for phase in SWEEPS:
        try:
            phases[phase] = load_line_results(out / "onboard", phase, lambda t: truth_stamp(lrf_t, t))
        except FileNotFoundError:  # a plan without this phase
            continue
    return _table(phases, truth, origin_s(run))


def direct_line_table(name: str, seed: int | None) -> dict[tuple[str, int], tuple[float, float, float]]:
    """The same table for a direct run of the scenario, in-process (direct mode writes no line files)."""
    scn = load_scenario(name)
    if seed is not None:
        scn = dataclasses.replace(scn, seed=seed)
    run_ = simulate_run(scn)
    try:
        truth = {f"attitude/{k}": v for k, v in run_.bench.world.truth.channel("attitude").items()}
        return _table(run_.output.lines, truth, 0.0)
    finally:
        run_.bench.close()


def _table(phases: dict, truth: dict, t0: float) -> dict[tuple[str, int], tuple[float, float, float]]:
    att_t = np.asarray(truth["attitude/t"], dtype=float)
    roll, pitch = truth["attitude/roll_rad"], truth["attitude/pitch_rad"]
    table = {}
    for phase, lines in phases.items():
        for line in lines:
            mid = line.t_s + 0.5 * LRF_ROTATION_S
            err_r = line.attitude.roll - np.interp(mid, att_t, roll)
            err_p = line.attitude.pitch - np.interp(mid, att_t, pitch)
            k = round((line.t_s - t0) / LRF_ROTATION_S)
            table[(phase, k)] = (math.degrees(err_r), math.degrees(err_p), math.degrees(line.tilt_rad))
    return table


def compare_lines(a: dict, b: dict) -> dict:
    """Lines two runs share, lines only one has, and the largest differences on the shared ones."""
    shared = sorted(set(a) & set(b))
    if not shared:
        return {"shared": 0, "only_first": len(a), "only_second": len(b)}
    d = np.abs(np.array([a[k] for k in shared]) - np.array([b[k] for k in shared]))
    same_error = int(np.sum(np.max(d[:, :2], axis=1) < 1e-6))
    return {"shared": len(shared), "only_first": len(set(a) - set(b)), "only_second": len(set(b) - set(a)),
            "same_attitude_error": same_error, "max_attitude_error_diff_deg": round(float(d[:, :2].max()), 6),
            "max_tilt_diff_deg": round(float(d[:, 2].max()), 4),
            "median_tilt_diff_deg": round(float(np.median(d[:, 2])), 4)}


def spread(values: list[float]) -> float | None:
    """(max - min) / |median| of finite values (None when fewer than two or all zero)."""
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if len(vals) < 2:
        return None
    med = abs(float(np.median(vals)))
    width = max(vals) - min(vals)
    return 0.0 if width == 0 else (round(width / med, 5) if med > 0 else math.inf)


def summarise(hil: list[dict], direct: dict | None, direct_lines: dict | None = None) -> dict:
    """Verdicts, the per-criterion values and spreads, the metrics beyond 1 %, the per-line agreement."""
    names = sorted({k for r in hil for k in r["metrics"]} - TIMING)
    crit = sorted({k for r in hil for k in r["criteria"]})
    rows = {}
    for key in names:
        vals = [r["metrics"].get(key) for r in hil]
        row = {"hil_spread": spread(vals)}
        if direct is not None and direct["metrics"].get(key) is not None:
            ref = direct["metrics"][key]
            row["vs_direct"] = max((spread([v, ref]) or 0.0) for v in vals if v is not None) if any(
                v is not None for v in vals) else None
        rows[key] = row
    beyond = {k: v for k, v in rows.items()
              if (v["hil_spread"] or 0) > 0.01 or (v.get("vs_direct") or 0) > 0.01}
    out = {"verdicts": [r["passed"] for r in hil], "failed": [r["failed"] for r in hil],
           "criteria": {k: {"hil": [r["criteria"].get(k) for r in hil],
                            "direct": None if direct is None else direct["criteria"].get(k),
                            **rows.get(k, {})} for k in crit},
           "metrics_beyond_1pct": beyond, "metrics_compared": len(rows)}
    tables = [line_table(r) for r in hil if r["exit"] in (0, 1)]
    if len(tables) >= 2:
        out["lines_hil_vs_first_hil"] = [compare_lines(tables[0], t) for t in tables[1:]]
    if direct_lines is not None and tables:
        out["lines_hil_vs_direct"] = [compare_lines(direct_lines, t) for t in tables]
    return out


def main() -> None:
    """Run each scenario ``--runs`` times in its own mode and once direct; print the JSON."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--scenarios", nargs="+", default=list(CI_SUITE))
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--out", type=Path, default=Path("out/bench_one_seed"))
    parser.add_argument("--no-direct", action="store_true")
    parser.add_argument("--speed", type=float, default=None,
                        help="the HIL runs' pace (rover-bench run --speed; its wall budget grows with it)")
    args = parser.parse_args()
    report: dict = {"benchmark": "one_seed", "runs": args.runs, "seed": args.seed, "speed": args.speed,
                    "cores": os.cpu_count(),
                    "load_before": [round(x, 2) for x in os.getloadavg()], "scenarios": {}}
    for name in args.scenarios:
        direct = None if args.no_direct else run_once(name, args.out / name / "direct", "direct", args.seed)
        hil = [run_once(name, args.out / name / f"run{i}", None, args.seed, args.speed)
               for i in range(args.runs)]
        lines = None if args.no_direct or not any(r["mode"] == "hil" for r in hil) else direct_line_table(
            name, args.seed)
        report["scenarios"][name] = {"runs": hil, "direct": direct, **summarise(hil, direct, lines)}
        print(json.dumps({"done": name, "verdicts": [r["passed"] for r in hil]}), file=sys.stderr, flush=True)
    report["load_after"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(report, indent=1, default=str))


if __name__ == "__main__":
    main()
