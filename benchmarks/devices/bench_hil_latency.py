"""HIL latency: from the end of a scan line in simulated time (the world stepping past it, paced to the
wall) to the onboard having decoded it; median and p99 over >= 1000 lines at speed 1.0, and the
largest speed factor at which no line is lost. Prints JSON. The onboard runs through benchmarks/stamps.py,
which notes when each line is decoded (OUT/onboard/receive_times.npz).

Run: .venv/bin/python benchmarks/devices/bench_hil_latency.py [--speeds 1 2 4 8 16] [--duration 30]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from scenarios.format.loader import load_scenario
from scenarios.runners.hil import run

STAMPED_ONBOARD = (sys.executable, str(Path(__file__).resolve().parents[1] / "stamps.py"), "onboard")
"""rover-onboard with its lines stamped when decoded (benchmarks/stamps.py)."""


def latency_ms(onboard_dir: Path) -> np.ndarray:
    """Decode time minus emission time of each line both sides saw (ms)."""
    with np.load(onboard_dir / "receive_times.npz") as r, np.load(onboard_dir / "emitted.npz") as e:
        received, emitted = r["times"], e["times"]
    sent = {round(t, 3): w for t, w in emitted}
    lat = [w - sent[round(t, 3)] for t, w in received if round(t, 3) in sent]
    return 1e3 * np.asarray(lat)


def achieved_speed(metrics: dict) -> float | None:
    """Simulated seconds per wall second actually reached (below the request when the world lags)."""
    sim, wall = metrics.get("sim_s"), metrics.get("wall_s")
    return sim / wall if sim and wall else None


def max_lossless_speed(runs: list[dict]) -> float | None:
    """The largest requested speed below the first one that lost a line (speeds in increasing order)."""
    best = None
    for run_ in sorted(runs, key=lambda r: r["speed"]):
        if run_["lines_lost"] or run_["onboard_lines_lost"]:
            break
        best = run_["speed"]
    return best


def main() -> None:
    """Run flat_standing in HIL at each speed; print the latency and the lossless speed as JSON."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--speeds", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0, 16.0])
    parser.add_argument("--duration", type=float, default=30.0)
    args = parser.parse_args()
    scn = dataclasses.replace(load_scenario("flat_standing", mode="hil"), duration_s=args.duration)
    out: dict = {"scenario": scn.name, "runs": []}
    for speed in args.speeds:
        with tempfile.TemporaryDirectory() as tmp:
            metrics = run(scn, Path(tmp), speed=speed, onboard_command=STAMPED_ONBOARD)["metrics"]
            lat = latency_ms(Path(tmp) / "onboard")
        out["runs"].append({"speed": speed, "lines": len(lat), "lines_lost": metrics["lines_lost"],
                            "onboard_lines_lost": metrics["onboard_lines_lost"],
                            "median_ms": float(np.median(lat)) if len(lat) else None,
                            "p99_ms": float(np.percentile(lat, 99)) if len(lat) else None,
                            "max_lag_s": metrics["max_lag_s"],
                            "achieved_speed": achieved_speed(metrics)})
    out["max_lossless_speed"] = max_lossless_speed(out["runs"])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
