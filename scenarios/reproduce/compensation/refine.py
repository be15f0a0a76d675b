"""Attitude refined by the scans, against the attitude sensor's bound: ``ramp_pitch`` in direct mode.

For each bound (+-1, +-2, +-3 deg, uniform, one draw per line on pitch and roll) and each seed,
``ramp_pitch`` runs with and without ``[estimator] refine_attitude`` (the refinement's prior sigma is
the uniform bound's std, bound / sqrt(3)). Reported per bound: the compensated mesh error against
the standing scan (the scenario's criterion) and the truth error (equation 2 of every moving point
against the true hit point), mean over seeds, and the error with a perfect sensor (the floor
without refinement). The matcher fits the attitude relative to the standing map, so the mesh error
measures what it fits; the truth error is the independent check (it keeps the map's own frame
error: the standing sweep's mean attitude error).
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from scenarios.format.loader import load_scenario
from scenarios.format.schema import AttitudeErrorConfig, Scenario
from scenarios.reproduce.common import checks_passed, format_table, print_block, print_checks, seeds_of
from scenarios.reproduce.compensation.fig9 import run_seed

BOUNDS_DEG = (1.0, 2.0, 3.0)
TARGET_MM = 15.0
"""Must hold: at +-2 deg with refinement, ramp_pitch's compensated mesh error at most this."""
METRICS = ("compensated_mesh_error_mm", "compensated_truth_error_mm")


def scenario(bound_deg: float, refine: bool, seed_offset: int = 0) -> Scenario:
    """ramp_pitch with a uniform +-bound_deg sensor (0: perfect), refined or not."""
    scn = load_scenario("ramp_pitch", mode="direct")
    att = AttitudeErrorConfig(mode="uniform", bound_deg=bound_deg, axes="both", per_line=True) \
        if bound_deg > 0 else AttitudeErrorConfig()
    opts = dataclasses.replace(scn.estimator, refine_attitude=refine)
    if refine and bound_deg > 0:
        opts = dataclasses.replace(opts, attitude_sigma_deg=bound_deg / math.sqrt(3.0))
    return dataclasses.replace(scn.with_overrides(seed=scn.seed + seed_offset), attitude_error=att,
                               estimator=opts)


def measure(bound_deg: float, refine: bool, seeds: int) -> dict[str, float]:
    """Mean over seeds of the compensated mesh and truth errors (mm)."""
    runs = [run_seed(scenario(bound_deg, refine, k)) for k in range(seeds)]
    return {m: round(float(np.mean([r[m] for r in runs])), 2) for m in METRICS}


def compute(seeds: int = 3, bounds: tuple[float, ...] = BOUNDS_DEG) -> dict:
    """The table: per bound, without and with refinement; the perfect sensor's floor; the checks."""
    table = {f"{b:g}": {"sensor": measure(b, False, seeds), "refined": measure(b, True, seeds)}
             for b in bounds}
    floor = measure(0.0, False, seeds)
    checks = {}
    if "2" in table:
        checks[f"refined, +-2 deg: compensated mesh error <= {TARGET_MM:g} mm"] = \
            table["2"]["refined"]["compensated_mesh_error_mm"] <= TARGET_MM
    checks["refined beats the sensor at every bound (truth error)"] = all(
        v["refined"]["compensated_truth_error_mm"] < v["sensor"]["compensated_truth_error_mm"]
        for v in table.values())
    for b, v in table.items():
        checks[f"refined at +-{b} deg beats a perfect sensor without refinement (truth error)"] = \
            v["refined"]["compensated_truth_error_mm"] < floor["compensated_truth_error_mm"]
    return {"refine": table, "perfect_sensor": floor, "seeds": seeds, "scenario": "ramp_pitch",
            "checks": checks,
            "metric": "mean over seeds; mesh: |Z - Z'| vs the standing scan; truth: eq. 2, mm"}


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce refine [--seeds N]``: the table and its checks as JSON."""
    result = compute(seeds_of(args, 3))
    rows = [[f"+-{b}", *(v[k][m] for k in ("sensor", "refined") for m in METRICS)]
            for b, v in result["refine"].items()]
    floor = result["perfect_sensor"]
    rows.append(["perfect", floor[METRICS[0]], floor[METRICS[1]], "", ""])
    print_block("ramp_pitch: attitude sensor bound x scan refinement (mm)",
                format_table(["bound", "mesh", "truth", "mesh refined", "truth refined"], rows))
    print_checks(result["checks"])
    result["passed"] = checks_passed(result["checks"])
    return result
