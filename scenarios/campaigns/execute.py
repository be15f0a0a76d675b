"""One campaign run, as a Dask task: the scenario in direct mode, judged, flattened into one table row.

A run that raises becomes an error row (status ``error``, passed false, the exception and its
traceback), never a pass and never a missing row.
"""

from __future__ import annotations

import math
import os
import socket
import tempfile
import time
import traceback
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

STATUSES = ("pass", "fail", "error")
"""Status of a row: every criterion passed, a criterion failed, the run raised."""
TIMING_COLUMNS = ("wall_s", "real_time_factor", "worker", "finished_utc")
"""Columns that depend on the machine, not on the run's parameters."""


def scalar_metrics(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The metrics that fit a table cell: numbers, booleans and strings (arrays and tables left out)."""
    out: dict[str, Any] = {}
    for name, value in metrics.items():
        if isinstance(value, bool | np.bool_):
            out[name] = bool(value)
        elif isinstance(value, int | np.integer):
            out[name] = int(value)
        elif isinstance(value, float | np.floating):
            out[name] = float(value)
        elif isinstance(value, str):
            out[name] = value
    return out


def criteria_columns(results: list) -> dict[str, bool]:
    """``ok.METRIC`` per criterion (a second criterion on the same metric gets ``ok.METRIC.2``)."""
    out: dict[str, bool] = {}
    for r in results:
        name, n = f"ok.{r.metric}", 2
        while name in out:
            name, n = f"ok.{r.metric}.{n}", n + 1
        out[name] = bool(r.passed)
    return out


MEASURES = ("scenario", "line_travel")
"""What a run measures: the direct runner's judged metrics, or the per-line travel error of Figure 15."""


def run_one(key: str, data: dict[str, Any], source: str, measure: str = "scenario") -> dict[str, Any]:
    """Run one scenario (its TOML data) in direct mode and return its row; never raises."""
    started = time.perf_counter()
    row: dict[str, Any] = {"key": key}
    try:
        row.update(_judged(data, source, measure))
    except Exception as exc:  # the row records the failure; the campaign goes on
        row.update(error_row(f"{type(exc).__name__}: {exc}", traceback.format_exc()))
    row["wall_s"] = time.perf_counter() - started
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def error_row(error: str, trace: str) -> dict[str, Any]:
    """The columns of a run that did not finish."""
    return {"status": "error", "passed": False, "error": error, "traceback": trace}


def line_travel(scn: Any) -> dict[str, Any]:
    """The Figure 15 measure of a scenario: every moving line matched from a true prior by its matcher."""
    from estimator.slip.matching import get_matcher
    from scenarios.judging.judge import split_phases
    from scenarios.judging.line_travel import line_errors_mm, line_metrics
    from scenarios.runners.direct import simulate

    bench, results, _ = simulate(scn)
    try:
        ref, moving = split_phases(results, bench.timeline)
        rover = bench.world.truth.channel("rover")
    finally:
        bench.close()
    name = scn.estimator.matcher
    err, ms = line_errors_mm({name: get_matcher(name)}, ref, moving, rover)
    return {"moving_lines": len(moving), **line_metrics(err[name], ms[name])}


def _judged(data: dict[str, Any], source: str, measure: str) -> dict[str, Any]:
    from scenarios.format.criteria import evaluate_all
    from scenarios.format.loader import parse_scenario
    from scenarios.runners.direct import run

    scn = parse_scenario(data, source, mode="direct", measure=measure)
    if measure == "line_travel":
        metrics = line_travel(scn)
    else:
        with tempfile.TemporaryDirectory(prefix="rover-campaign-") as tmp:
            metrics = run(scn, Path(tmp))["metrics"]
    results = evaluate_all(scn.criteria, metrics)
    passed = all(r.passed for r in results)
    row = {"status": "pass" if passed else "fail", "passed": passed, "error": None, "traceback": None}
    values = scalar_metrics(metrics)
    row.update({name: v for name, v in values.items() if name not in row})
    row.update(criteria_columns(results))
    rtf = row.get("real_time_factor")
    if isinstance(rtf, float) and not math.isfinite(rtf):
        row["real_time_factor"] = None
    return row
