"""Direct and HIL mode against each other: the same scenarios, the same onboard controller, their figures.

Both modes play the plan with the onboard program's controller (direct: in-process; HIL: the
``rover-onboard`` process on the emulators' ports). Runs each scenario once in each mode (same
seed) and prints one JSON object: the judged figures of both modes, HIL / direct for each, and
whether each ratio lies within 10 %. Alarm delays are printed as differences (s), not ratios: they
are a few tenths of a second, counted in 50 ms lines.
Run: .venv/bin/python benchmarks/devices/bench_direct_vs_hil.py [--speed 2] [--scenarios ramp_pitch,...]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from scenarios.format.loader import load_scenario
from scenarios.runners import direct, hil

SCENARIOS = ("ramp_pitch", "three_wheel_roll", "slip_ramp")
RATIO_METRICS = ("compensated_mesh_error_mm", "uncompensated_mesh_error_mm", "compensated_truth_error_mm",
                 "slip_rmse", "travel_rmse_mm")
"""Figures compared as HIL / direct (those a scenario produces)."""
DIFF_METRICS = ("warning_delay_s", "stuck_delay_s", "false_alarms", "lines_lost", "moving_lines")
"""Figures compared as HIL - direct."""


def compare(name: str, speed: float, out: Path) -> dict:
    """One scenario in both modes: figures, ratios and differences."""
    scn = load_scenario(name)
    runs = {"direct": direct.run(scn, out / name / "direct")["metrics"],
            "hil": hil.run(scn, out / name / "hil", speed=speed)["metrics"]}
    row: dict = {"seed": scn.seed}
    for key in (*RATIO_METRICS, *DIFF_METRICS):
        if key not in runs["direct"] or key not in runs["hil"]:
            continue
        d, h = float(runs["direct"][key]), float(runs["hil"][key])
        entry = {"direct": d, "hil": h}
        if key in RATIO_METRICS:
            entry["hil_over_direct"] = h / d if d else float("nan")
            entry["within_10pct"] = bool(abs(h / d - 1.0) <= 0.10) if d else False
        else:
            entry["hil_minus_direct"] = h - d
        row[key] = entry
    row["real_time_factor"] = {m: float(runs[m]["real_time_factor"]) for m in runs}
    return row


def main(argv: list[str] | None = None) -> dict:
    """Every scenario asked for; the JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=2.0, help="HIL speed factor (default 2)")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-direct-vs-hil-") as tmp:
        rows = {name: compare(name, args.speed, Path(tmp)) for name in args.scenarios.split(",")}
    within = [e["within_10pct"] for r in rows.values() for e in r.values()
              if isinstance(e, dict) and "within_10pct" in e]
    return {"benchmark": "direct_vs_hil", "hil_speed": args.speed, "scenarios": rows,
            "all_ratios_within_10pct": all(within)}


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
