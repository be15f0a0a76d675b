"""A suite of 3 direct runs on 2 jobs against the sum of its runs' own times (issue 22: at most 0.6).

Runs ``CI=true rover-bench run --suite ci --mode direct --jobs J --out DIR`` (the mission's CI suite,
ramp_pitch, three_wheel_roll and slip_ramp, in direct mode) through the console script, for each
``--jobs`` given, and reads each suite.json: the suite's wall time, the runs' own times (their
``duration_wall_s``: set-up, simulation and judging), their sum and the ratio ``wall_over_runs``, and
each child's whole time (``process_wall_s``: start-up, the run, its result and report), their sum and the
ratio against it, and per run when its result was final (``result_s``) and how it started. ``--start``
runs the suite once per start method given (``fork``: forked from the suite with the modules imported,
``exec``: a fresh interpreter per run, ROVER_BENCH_SUITE_START=exec), interleaved when ``--repeat`` > 1.
Prints JSON.

Run: .venv/bin/python benchmarks/suites/bench_suite_jobs.py [--jobs 2 1] [--suite ci] [--start fork exec]
     [--repeat N] [--out out/bench_suite]
The machine is shared: the JSON carries the load average at each suite's start (suite.json's host).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

CLI = Path(sys.executable).with_name("rover-bench")
TARGET = 0.6
"""Issue 22: a suite of 3 direct runs on 2 jobs takes at most 0.6 of the sum of its runs' own times."""


def run_suite(suite: str, jobs: int, out: Path, start: str = "fork") -> dict:
    """One suite through the console script; the figures of its suite.json."""
    cmd = [str(CLI), "run", "--suite", suite, "--mode", "direct", "--jobs", str(jobs), "--out", str(out)]
    env = {**os.environ, "CI": "true", "QT_QPA_PLATFORM": "offscreen", "ROVER_BENCH_SUITE_START": start}
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    outer = time.perf_counter() - t0
    summary = json.loads((out / "suite.json").read_text())
    runs = summary["runs"]
    own = [r["wall_s"] for r in runs]
    whole = [r["process_wall_s"] for r in runs]
    return {"jobs": jobs, "start": start, "exit": proc.returncode, "verdict": summary["verdict"],
            "load_at_start": summary["host"].get("loadavg_1_5_15"), "command_wall_s": round(outer, 1),
            "suite_wall_s": summary["wall_s"], "runs_wall_s": summary["runs_wall_s"],
            "wall_over_runs": summary["wall_over_runs"],
            "children_whole_s": round(sum(whole), 1),
            "wall_over_children": round(summary["wall_s"] / sum(whole), 3) if sum(whole) > 0 else None,
            "outside_runs_s": round(sum(whole) - sum(own), 1),
            "runs": [{"name": r["name"], "own_s": r["wall_s"], "whole_s": r["process_wall_s"],
                      "result_s": r.get("result_s"), "started_s": r["started_s"], "start": r.get("start"),
                      "verdict": r["verdict"]} for r in runs]}


def main() -> None:
    """Each --jobs once, in order; the JSON with the target."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--jobs", type=int, nargs="+", default=[2])
    parser.add_argument("--suite", default="ci")
    parser.add_argument("--start", nargs="+", choices=("fork", "exec"), default=["fork"])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("out/bench_suite"))
    args = parser.parse_args()
    results = [run_suite(args.suite, jobs, args.out / f"{start}-jobs{jobs}-{k}", start)
               for k in range(args.repeat) for jobs in args.jobs for start in args.start]
    two = [r for r in results if r["jobs"] == 2 and r["start"] == args.start[0]]
    print(json.dumps({"benchmark": "suite_jobs", "suite": args.suite, "mode": "direct",
                      "cores": os.cpu_count(), "target_wall_over_runs": TARGET,
                      "met": None if not two else all(r["wall_over_runs"] <= TARGET for r in two),
                      "results": results}, indent=1))


if __name__ == "__main__":
    main()
