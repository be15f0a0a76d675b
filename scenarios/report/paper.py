"""The paper beside the run: for a scenario that reproduces a result of the paper (ramp_pitch and
three_wheel_roll: Figure 9 and Table 4; slip_ramp: Figure 16), the paper's value next to the run's.

The paper's numbers are the reproductions' own (scenarios.reproduce.compensation.fig9: ``PAPER`` read
from Figure 9's bars, ``TABLE4``); Figure 16 states no number, only two claims, which the run's slip
series are measured against here (root mean square error after the first 3 s of the drive).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from scenarios.report.criteria import number, unit_of

SETTLE_S = 3.0
"""The slip series are compared from this long after the drive's first estimate (as slip_rmse is)."""


@dataclass(frozen=True)
class PaperRow:
    """One quantity: what the paper says (and where), what the run measured."""

    quantity: str
    source: str
    paper: str
    run: str


def _compensation(experiment: str, metrics: Mapping[str, Any]) -> list[PaperRow]:
    from scenarios.reproduce.compensation.fig9 import PAPER, TABLE4

    paper, table4 = PAPER[experiment], TABLE4[experiment]
    number_of = "1" if experiment == "exp1" else "2"
    fig = f"Figure 9, Exp {number_of}"
    rows = []
    for kind in ("compensated", "uncompensated"):
        metric = f"{kind}_mesh_error_mm"
        rows.append(PaperRow(f"mean |Z - Z'| {kind} ({metric})", fig, f"about {paper[f'{kind}_mm']:g} mm",
                             _metric(metrics, metric)))
    ratio = paper["compensated_mm"] / paper["uncompensated_mm"]
    rows.append(PaperRow("compensated / uncompensated", fig, f"about {ratio:.2g}",
                         _metric(metrics, "compensated_over_uncompensated")))
    for axis in ("pitch", "roll"):
        spans = [run[f"{axis}_deg"] for run in table4.values()]
        for end, pick in (("min", 0), ("max", 1)):
            metric = f"{axis}_{end}_deg"
            values = " / ".join(f"{span[pick]:g}" for span in spans)
            rows.append(PaperRow(f"{axis} {end} during the drive ({metric})", f"Table 4, Exp {number_of} "
                                 "runs (1) / (2)", f"{values} deg", _metric(metrics, metric)))
    return rows


def _metric(metrics: Mapping[str, Any], name: str) -> str:
    if name not in metrics:
        return "not measured"
    unit = unit_of(name)
    return f"{number(metrics[name])}{' ' + unit if unit else ''}"


def _rmse(err: np.ndarray) -> float:
    err = err[np.isfinite(err)]
    return float(np.sqrt(np.mean(err**2))) if len(err) else float("nan")


def _fig16(metrics: Mapping[str, Any], arrays: Mapping[str, np.ndarray] | None) -> list[PaperRow]:
    if arrays is None or "slip_t_s" not in arrays:
        run = "the run kept no slip series"
        return [PaperRow("raw equation 4 against the spline", "Figure 16", "far too noisy", run),
                PaperRow("the spline's error over time", "Figure 16", "approaches the truth as time goes on",
                         run)]
    t, true = arrays["slip_t_s"], arrays["slip_true"]
    valid = np.isfinite(arrays["slip_filter"])
    start = float(t[valid].min()) if valid.any() else float(t.min()) if len(t) else 0.0
    after = t >= start + SETTLE_S
    err = {k: arrays[k] - true for k in ("slip_eq4", "slip_spline", "slip_filter") if k in arrays}
    rmse = {k: _rmse(v[after]) for k, v in err.items()}
    rows = [PaperRow("raw equation 4 against the spline (F-1 + M-2 in the paper; the run's matcher here)",
                     "Figure 16", "raw eq. 4 far too noisy; a quadratic spline of the travel is used",
                     f"RMSE eq. 4 {number(rmse.get('slip_eq4'), 3)}, "
                     f"spline {number(rmse.get('slip_spline'), 3)}, "
                     f"the project's filter {number(rmse.get('slip_filter'), 3)} (slip_rmse "
                     f"{number(metrics.get('slip_rmse'), 3)})")]
    if "slip_spline" in err and after.any():
        mid = 0.5 * (float(t[after].min()) + float(t[after].max()))
        halves = [_rmse(err["slip_spline"][after & (t < mid)]), _rmse(err["slip_spline"][after & (t >= mid)])]
        rows.append(PaperRow("the spline's error over time", "Figure 16",
                             "approaches the truth as time goes on",
                             f"RMSE 1st half {number(halves[0], 3)}, 2nd half {number(halves[1], 3)}"))
    return rows


PAPER_RESULTS: dict[str, tuple[str, Callable[[Mapping[str, Any], Any], list[PaperRow]]]] = {
    "ramp_pitch": ("Experiment 1 of section 4 (pitch only): Figure 9 and Table 4",
                   lambda m, a: _compensation("exp1", m)),
    "three_wheel_roll": ("Experiment 2 of section 4 (pitch and roll): Figure 9 and Table 4",
                         lambda m, a: _compensation("exp2", m)),
    "slip_ramp": ("Figure 16 of section 5: the slip ratio rising from 0 to 1", _fig16),
}
"""Scenario name -> (which result of the paper it reproduces, its rows)."""


def paper_rows(scenario: str, metrics: Mapping[str, Any],
               arrays: Mapping[str, np.ndarray] | None) -> tuple[str, list[PaperRow]] | None:
    """The paper's result beside the run's, for a scenario that reproduces one (else None)."""
    entry = PAPER_RESULTS.get(scenario)
    if entry is None:
        return None
    title, rows = entry
    return title, rows(metrics, arrays)
