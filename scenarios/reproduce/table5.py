"""Table 5 of the paper: compute time of F-1 + M-1 and F-1 + M-2 for 1, 2, 5, 10 partitions (bench lines)."""

from __future__ import annotations

import argparse
import time

import numpy as np

from estimator.slip.matchers.paper import FeatureMatchConfig
from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.travel import TravelConfig, level_line, reference_map
from scenarios.reproduce.common import format_table, one_core, print_block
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


def compute(n_lines: int = 100) -> dict:
    """Median per-line time (ms) of each method and partition count on one core, and relative to F1+M2 (1)."""
    ref, moving, rover, _ = bench_lines(duration_s=6.0)
    rm, _ = reference_map(ref, TravelConfig())
    lines = moving[:: max(1, len(moving) // n_lines)][:n_lines]
    ms: dict[str, list[float]] = {"F1+M1": [], "F1+M2": []}
    with one_core() as core:
        for name, m in (("F1+M1", "M1"), ("F1+M2", "M2")):
            for parts in PARTITIONS:
                matcher = get_matcher(m, FeatureMatchConfig(n_features=2 * parts))
                ms[name].append(_time_ms(matcher, lines, rm, rover))
    unit = ms["F1+M2"][0]
    rel = {k: [round(v / unit, 3) for v in vals] for k, vals in ms.items()}
    ms = {k: [round(v, 4) for v in vals] for k, vals in ms.items()}
    return {"table5": {"ms": ms, "relative": rel, "unit_ms": round(unit, 4)}, "paper": PAPER,
            "partitions": list(PARTITIONS), "source": "real bench (PyBullet rays), slip_ramp lines",
            "lines": len(lines), "statistic": "median per line after one warm-up match",
            "cpu": f"one core (core {core})" if core is not None else "not pinned"}


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce table5``: prints the table beside the paper's, returns JSON."""
    result = compute()
    rows = []
    for k in ("F1+M1", "F1+M2"):
        t = result["table5"]
        rows.append([k + " (bench)", *t["relative"][k]])
        rows.append([k + " (paper)", *PAPER[k]])
        rows.append([k + " ms", *t["ms"][k]])
    print_block(f"Table 5 ({result['source']}; unit {result['table5']['unit_ms']:.2f} ms, paper ~5 ms)",
                format_table(["method", *map(str, PARTITIONS)], rows))
    return result
