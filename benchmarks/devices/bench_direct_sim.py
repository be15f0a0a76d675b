"""Direct-mode speed: a moving rover with a full 10 s tilt sweep (200 lines of 761 rays), one core.

Direct mode runs the onboard app in-process (its controller plays the plan, its pipeline processes
the lines) over the in-process devices, exactly as ``rover-bench run --mode direct`` does. Prints
one JSON object: the real-time factor of the moving sweep (simulated seconds per wall second) and
where the wall time goes (physics, each sensor model, the onboard app), as medians over repeated
runs in this one process. The process is pinned to one core; the CPU-time
factor is the one to quote when other work shares the machine.
Run: .venv/bin/python benchmarks/devices/bench_direct_sim.py
A/B against another checkout (e.g. ``git worktree add /tmp/before COMMIT``), interleaved A B, B A, ...,
each run a fresh process of ``main(2)`` from its own tree, medians and the pair ratios (this tree / other):
.venv/bin/python benchmarks/devices/bench_direct_sim.py --against /tmp/before --pairs 6
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from estimator.onboard.app import OnboardApp
from scenarios.format.loader import loads_scenario
from scenarios.reproduce.common import one_core
from scenarios.runners.direct import onboard_config
from scenarios.runners.in_process import InProcessDevices
from scenarios.runners.setup_world import build_bench

TARGET_REAL_TIME_FACTOR = 15.0
"""Simulated seconds per wall second the moving sweep should reach on one core (issue 22)."""

SCENARIO = """
[scenario]
name = "bench_moving_sweep"
duration_s = 10.0
seed = 3
mode = "direct"
[terrain]
kind = "undulating"
[tilt]
reference = "none"
plan = "sweep"
start_deg = 90.0
end_deg = 20.0
[attitude_error]
mode = "uniform"
bound_deg = 1.0
[lrf]
preset = "ideal"
noise_mm = 10.0
"""


class Timed:
    """Wraps a sensor model and adds up the wall time of its updates."""

    def __init__(self, sensor: object) -> None:
        self.sensor, self.wall_s = sensor, 0.0

    def update(self, world: object, t_prev_s: float, t_now_s: float) -> list:
        """The wrapped sensor's update, timed."""
        t0 = time.perf_counter()
        out = self.sensor.update(world, t_prev_s, t_now_s)
        self.wall_s += time.perf_counter() - t0
        return out


def one_run() -> dict:
    """Build the world and tilt to the start angle (not timed), then time the moving sweep part by part."""
    scn = loads_scenario(SCENARIO)
    bench = build_bench(scn)
    world = bench.world
    world.sensors = [Timed(s) for s in world.sensors]
    devices = InProcessDevices(bench)
    app = OnboardApp(onboard_config(scn, devices.wheels(bench)), devices.lrf, devices.can)

    def step() -> float:
        world.step()
        devices.route(world.drain())
        t1 = time.perf_counter()
        app.step()
        return time.perf_counter() - t1
    app.begin()
    while app.controller.phase != "moving":  # the controller turns the tilt to the start angle
        step()
    for s in world.sensors:
        s.wall_s = 0.0
    start = world.clock.t_s
    wall_est = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    while not app.controller.done:
        wall_est += step()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    sim_s = world.clock.t_s - start
    app.flush()
    lines = app.collector.counts()["moving"]
    sensors = {type(s.sensor).__name__: s.wall_s for s in world.sensors}
    bench.close()
    sensor_total = sum(sensors.values())
    return {"wall_s": wall, "cpu_s": cpu, "sim_s": sim_s, "lines": lines, "estimator_s": wall_est,
            "sensors_s": sensors, "physics_and_world_s": wall - wall_est - sensor_total}


def main(repeats: int = 5) -> dict:
    """Median over runs; pinned to one core."""
    with one_core():
        runs = [one_run() for _ in range(repeats)]
    med = statistics.median
    wall = med(r["wall_s"] for r in runs)
    sensor_names = runs[0]["sensors_s"].keys()
    out = {
        "benchmark": "direct_sim_moving_sweep",
        "repeats": repeats,
        "sim_s": round(runs[0]["sim_s"], 3),
        "scan_lines": runs[0]["lines"],
        "rays_per_line": 761,
        "wall_s_median": wall,
        "real_time_factor_median": runs[0]["sim_s"] / wall,
        "real_time_factor_min": min(r["sim_s"] / r["wall_s"] for r in runs),
        "cpu_s_median": med(r["cpu_s"] for r in runs),
        "real_time_factor_cpu_median": runs[0]["sim_s"] / med(r["cpu_s"] for r in runs),
        "target_real_time_factor": TARGET_REAL_TIME_FACTOR,
        "where_the_time_goes_s_median": {
            "physics_and_world": med(r["physics_and_world_s"] for r in runs),
            **{f"sensor_{n}": med(r["sensors_s"][n] for r in runs) for n in sensor_names},
            "onboard_app": med(r["estimator_s"] for r in runs),
        },
    }
    out["meets_target"] = out["real_time_factor_median"] >= TARGET_REAL_TIME_FACTOR
    return out


_CHILD = ("import json, os, sys; sys.path[:0] = [os.getcwd(), 'benchmarks/devices']; "
          "import bench_direct_sim as b; print('RESULT' + json.dumps(b.main({repeats})))")


def run_in(tree: Path, repeats: int = 2) -> dict:
    """``main(repeats)`` in a fresh process from ``tree``'s own code, with the load average at its start."""
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, "-c", _CHILD.format(repeats=repeats)], cwd=tree, check=True,
                         capture_output=True, text=True).stdout
    return {**json.loads(out.split("RESULT", 1)[1]), "load_at_start": load}


def pair_summary(here: list[dict], other: list[dict]) -> dict:
    """Medians of each side and the per-pair ratios (here / other) of the CPU-time and wall factors."""
    med = statistics.median
    out: dict = {"pairs": len(here)}
    for key in ("real_time_factor_cpu_median", "real_time_factor_median"):
        ratios = [h[key] / o[key] for h, o in zip(here, other, strict=True)]
        out[key] = {"here": med(h[key] for h in here), "other": med(o[key] for o in other),
                    "pair_ratio_median": med(ratios), "pair_ratio_min": min(ratios),
                    "pair_ratio_max": max(ratios)}
    loads = [r["load_at_start"] for r in here + other]
    out["load_at_start"] = {"min": min(loads), "max": max(loads)}
    return out


def against(other: Path, pairs: int) -> dict:
    """Interleaved A/B of this tree against ``other``: A B, B A, ... (so a drift of the machine cancels)."""
    here_tree = Path(__file__).resolve().parents[2]
    here: list[dict] = []
    theirs: list[dict] = []
    for i in range(pairs):
        sides = [(here_tree, here), (other, theirs)]
        for tree, runs in sides if i % 2 == 0 else sides[::-1]:
            runs.append(run_in(tree))
    return {"here": str(here_tree), "other": str(other), **pair_summary(here, theirs)}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", type=Path, help="another checkout to compare with, interleaved")
    parser.add_argument("--pairs", type=int, default=6, help="A/B pairs with --against (default 6)")
    args = parser.parse_args()
    print(json.dumps(against(args.against, args.pairs) if args.against else main(), indent=2))
