"""Figure 9 of the paper: Experiments 1 (pitch, ramp) and 2 (pitch and roll, three wheels), direct mode.

Each experiment is its library scenario (``ramp_pitch``, ``three_wheel_roll``) run in direct mode
over a few seeds (the scenario's seed, +1, +2, ...): the moving sweep's mean |Z - Z'| against the
mesh of the standing scan, without and with attitude compensation, and the true attitude ranges
beside Table 4.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from scenarios.format.loader import load_scenario
from scenarios.format.schema import Scenario
from scenarios.judging.judge import judge, lines_in_phase
from scenarios.reproduce.common import (
    checks_passed,
    format_table,
    out_dir_of,
    print_block,
    print_checks,
    seeds_of,
)
from scenarios.runners.direct import simulate

EXPERIMENTS = {"exp1": "ramp_pitch", "exp2": "three_wheel_roll"}
"""The paper's experiments and their library scenarios."""
PAPER = {"exp1": {"uncompensated_mm": 300.0, "compensated_mm": 20.0},
         "exp2": {"uncompensated_mm": 55.0, "compensated_mm": 20.0}}
"""Figure 9 of the paper (read from the bars, mm)."""
TABLE4 = {"exp1": {"run1": {"pitch_deg": [9.5, 10.4], "roll_deg": [0.0, 0.0]},
                   "run2": {"pitch_deg": [9.8, 11.2], "roll_deg": [0.0, 0.0]}},
          "exp2": {"run1": {"pitch_deg": [-3.2, 0.2], "roll_deg": [-4.1, 0.3]},
                   "run2": {"pitch_deg": [-3.4, 0.9], "roll_deg": [-5.1, 0.2]}}}
"""Table 4 of the paper: attitude during the runs (deg)."""
LIMITS = {"exp1": {"compensated_max_mm": 25.0, "uncompensated_min_mm": 150.0},
          "exp2": {"compensated_max_mm": 25.0, "uncompensated_min_mm": 35.0}}
"""The checks: compensated at most, uncompensated at least (mm)."""


def run_seed(scn: Scenario, duration_s: float | None = None) -> dict:
    """One direct-mode run of a scenario (optionally shortened) and its judged metrics."""
    if duration_s is not None:
        scn = dataclasses.replace(scn, duration_s=duration_s)
    bench, results, _ = simulate(scn)
    try:
        truth = bench.world.truth
        return judge(results, truth, bench.timeline,
                     lines_emitted_moving=lines_in_phase(truth.channel("lrf")["t"], bench.timeline),
                     average_standing=scn.estimator.average_standing).metrics
    finally:
        bench.close()


def run_experiment(name: str, seeds: int, duration_s: float | None = None) -> dict:
    """Mean over seeds of the mesh errors and their std (mm), and the attitude envelope (deg)."""
    base = load_scenario(name, mode="direct")
    runs = [run_seed(base.with_overrides(seed=base.seed + k), duration_s) for k in range(seeds)]
    out = {}
    for kind in ("uncompensated", "compensated"):
        out[f"{kind}_mm"] = float(np.mean([m[f"{kind}_mesh_error_mm"] for m in runs]))
        out[f"{kind}_std_mm"] = float(np.mean([m[f"{kind}_mesh_error_std_mm"] for m in runs]))
        out[f"{kind}_per_seed_mm"] = [float(m[f"{kind}_mesh_error_mm"]) for m in runs]
    ranges = {f"{a}_deg": [float(min(m[f"{a}_min_deg"] for m in runs)),
                           float(max(m[f"{a}_max_deg"] for m in runs))] for a in ("pitch", "roll")}
    out["seeds"] = [base.seed + k for k in range(seeds)]
    out["lines_lost"] = int(sum(m["lines_lost"] for m in runs))
    return {"fig9": out, "attitude": ranges}


def checks_of(fig9: dict) -> dict[str, bool]:
    """Compensated <= 25 mm; uncompensated >= 150 (exp1) / 35 (exp2) mm; compensation helps."""
    checks = {}
    for exp, lim in LIMITS.items():
        r = fig9[exp]
        checks[f"{exp}_compensated_le_{lim['compensated_max_mm']:g}mm"] = bool(
            r["compensated_mm"] <= lim["compensated_max_mm"])
        checks[f"{exp}_uncompensated_ge_{lim['uncompensated_min_mm']:g}mm"] = bool(
            r["uncompensated_mm"] >= lim["uncompensated_min_mm"])
        checks[f"{exp}_compensated_lt_uncompensated"] = bool(r["compensated_mm"] < r["uncompensated_mm"])
    return checks


def compute(seeds: int, duration_s: float | None = None) -> dict:
    """Both experiments, the checks, the paper's values and Table 4."""
    fig9, ranges = {}, {}
    for exp, name in EXPERIMENTS.items():
        done = run_experiment(name, seeds, duration_s)
        fig9[exp], ranges[exp] = done["fig9"], done["attitude"]
    checks = checks_of(fig9)
    return {"fig9": fig9, "paper": PAPER, "attitude_ranges": ranges, "table4": TABLE4,
            "scenarios": EXPERIMENTS, "seeds": seeds, "checks": checks, "passed": checks_passed(checks)}


def tables_text(result: dict) -> tuple[str, str]:
    """Figure 9 beside the paper, and the attitude ranges beside Table 4."""
    rows = []
    for exp in EXPERIMENTS:
        r, p = result["fig9"][exp], PAPER[exp]
        for kind in ("uncompensated", "compensated"):
            rows.append([exp, kind, r[f"{kind}_mm"], r[f"{kind}_std_mm"], p[f"{kind}_mm"],
                         r[f"{kind}_mm"] / p[f"{kind}_mm"]])
    fig = format_table(["exp", "case", "mean_abs_mm", "std_mm", "paper_mm", "ratio"], rows)
    rows = []
    for exp in EXPERIMENTS:
        a = result["attitude_ranges"][exp]
        rows.append([exp, "project", _span(a["pitch_deg"]), _span(a["roll_deg"])])
        for run, t in TABLE4[exp].items():
            rows.append([exp, f"paper {run}", _span(t["pitch_deg"]), _span(t["roll_deg"])])
    return fig, format_table(["exp", "source", "pitch_deg", "roll_deg"], rows)


def _span(pair: list[float]) -> str:
    return f"{pair[0]:+.2f} .. {pair[1]:+.2f}"


def write_chart(result: dict, out_dir: Path) -> Path:
    """Bar chart of Figure 9 (project with std error bars, and the paper's values)."""
    from scenarios.reproduce.plots import bar_chart_png

    exps = list(EXPERIMENTS)
    series = {}
    for kind in ("uncompensated", "compensated"):
        series[f"{kind} (bench)"] = ([result["fig9"][e][f"{kind}_mm"] for e in exps],
                                     [result["fig9"][e][f"{kind}_std_mm"] for e in exps])
    for kind in ("uncompensated", "compensated"):
        series[f"{kind} (paper)"] = ([PAPER[e][f"{kind}_mm"] for e in exps], [0.0] * len(exps))
    return bar_chart_png(out_dir / "fig9.png", ["Exp 1 (pitch)", "Exp 2 (pitch and roll)"], series,
                         f"Figure 9: mean |Z - Z'| against the standing mesh ({result['seeds']} seeds)",
                         "mean absolute error (mm)")


def run(seeds: int, out_dir: Path | None = None, duration_s: float | None = None) -> dict:
    """Compute, print, chart (when out_dir is given) and return the Figure 9 reproduction."""
    result = compute(seeds, duration_s)
    fig, table4 = tables_text(result)
    print_block(f"Figure 9 (direct mode, {seeds} seeds)", fig)
    print_block("Attitude during the moving part vs Table 4", table4)
    print_checks(result["checks"])
    if out_dir is not None:
        result["outputs"] = {"chart": str(write_chart(result, out_dir))}
    return result


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce fig9 [--seeds N] [--out DIR]`` (default 3 seeds)."""
    return run(seeds_of(args, 3), out_dir_of(args))
