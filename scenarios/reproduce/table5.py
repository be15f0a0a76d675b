"""Table 5 of the paper: compute time of F-1 + M-1 and F-1 + M-2 for 1, 2, 5, 10 partitions (bench lines)."""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from estimator.slip.matchers.paper import FeatureMatchConfig
from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.travel import TravelConfig, level_line, reference_map
from scenarios.reproduce.common import (
    checks_passed,
    format_table,
    one_core,
    print_block,
    print_checks,
    seeds_of,
)
from scenarios.reproduce.slip_common import bench_lines

PARTITIONS = (1, 2, 5, 10)
PAPER = {"F1+M1": [0.91, 1.22, 1.94, 3.93], "F1+M2": [1.0, 1.23, 2.01, 2.99]}
"""Table 5 (unit: F-1 with 1 partition + M-2, about 5 ms in Matlab)."""


def _time_ms(matcher, lines: list, rm, rover: dict) -> float:
    """Median wall time (ms) of one match per line, after one untimed warm-up match."""
    prepared = []
    for r in lines:
        y = float(np.interp(r.t_s, rover["t"], rover["forward_m"]))
        prepared.append((level_line(r, np.asarray(r.pose.position)), MatchPrior(y - 0.001, 0.001)))
    matcher.match(prepared[0][0], rm, prepared[0][1])
    times = []
    for line, prior in prepared:
        t0 = time.perf_counter()
        matcher.match(line, rm, prior)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


METHODS = {"F1+M1": "M1", "F1+M2": "M2", "F1+M2z": "M2z"}
"""Rows: the paper's two, and the project's M-2 with a height-offset fit."""
BUDGET_MS = 50.0
"""One pan rotation: the real-time budget of a match."""


def _seed_ms(seed_offset: int, n_lines: int) -> dict[str, list[float]]:
    """Median per-line time (ms) of each method and partition count on the lines of one slip_ramp terrain."""
    ref, moving, rover, _ = bench_lines(duration_s=6.0, seed_offset=seed_offset)
    rm, _ = reference_map(ref, TravelConfig())
    lines = moving[:: max(1, len(moving) // n_lines)][:n_lines]
    return {name: [_time_ms(get_matcher(m, FeatureMatchConfig(n_features=2 * parts)), lines, rm, rover)
                   for parts in PARTITIONS] for name, m in METHODS.items()}


def compute(n_lines: int = 100, seeds: int = 1) -> dict:
    """Per-line time (ms, the median over the seeds' medians) on one core, and relative to F1+M2 (1)."""
    with one_core() as core:
        per_seed = [_seed_ms(k, n_lines) for k in range(seeds)]
    ms = {k: [float(np.median([s[k][i] for s in per_seed])) for i in range(len(PARTITIONS))] for k in METHODS}
    unit = ms["F1+M2"][0]
    rel = {k: [round(v / unit, 3) for v in vals] for k, vals in ms.items()}
    ms = {k: [round(v, 4) for v in vals] for k, vals in ms.items()}
    return {"table5": {"ms": ms, "relative": rel, "unit_ms": round(unit, 4)}, "paper": PAPER,
            "checks": _checks(ms, rel), "seeds": seeds,
            "partitions": list(PARTITIONS), "source": "real bench (PyBullet rays), slip_ramp lines",
            "lines_per_seed": n_lines, "statistic": "median per line after one warm-up match",
            "cpu": f"one core (core {core})" if core is not None else "not pinned"}


def _checks(ms: dict, rel: dict) -> dict[str, bool]:
    """The paper's Table 5 claims, each a measured comparison."""
    grows = {k: bool(all(a < b for a, b in itertools.pairwise(v))) for k, v in rel.items()}
    return {
        "F1+M1 costs more with every partition count (paper 0.91 .. 3.93)": grows["F1+M1"],
        "F1+M2 costs more with every partition count (paper 1 .. 2.99)": grows["F1+M2"],
        "M-1 grows faster than M-2 from 1 to 10 partitions (paper 4.3x against 3.0x)": bool(
            rel["F1+M1"][-1] / rel["F1+M1"][0] > rel["F1+M2"][-1] / rel["F1+M2"][0]),
        f"every method and partition count within one pan rotation ({BUDGET_MS:g} ms)": bool(
            max(max(v) for v in ms.values()) < BUDGET_MS),
    }


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce table5 [--seeds N]``: the table beside the paper's and its checks; JSON."""
    result = compute(seeds=seeds_of(args, 1))
    rows = []
    for k in METHODS:
        t = result["table5"]
        rows.append([k + " (bench)", *t["relative"][k]])
        if k in PAPER:
            rows.append([k + " (paper)", *PAPER[k]])
        rows.append([k + " ms", *t["ms"][k]])
    print_block(f"Table 5 ({result['source']}; unit {result['table5']['unit_ms']:.2f} ms, paper ~5 ms)",
                format_table(["method", *map(str, PARTITIONS)], rows))
    print_checks(result["checks"])
    result["passed"] = checks_passed(result["checks"])
    return result
