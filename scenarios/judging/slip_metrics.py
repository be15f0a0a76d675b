"""Slip metrics of a run: the travel/slip stage (estimator.slip.travel) over the lines, judged on the truth.

A scenario with ``[estimator] slip = true`` (options ``matcher``, ``eq4_lines``) also runs the
travel stage; the metrics come from the truth log's "rover" channel (``slip_profile`` is the true
slip ratio, ``forward_m`` the true position along the start heading):

- ``slip_rmse``: filtered slip ratio against the true slip, after the first ``settle_s`` (3 s);
- ``warning_delay_s`` / ``stuck_delay_s``: first warning / stuck alarm after the true slip passes
  0.5 / 0.9 (inf when it never comes, negative when it comes early);
- ``false_alarms``: alarms raised before the true slip passes caution - hysteresis;
- ``travel_rmse_mm``, ``travel_valid_fraction``: per-line position against the truth.
"""

from __future__ import annotations

import math

import numpy as np

from estimator.slip.alarms import Level
from estimator.slip.travel import TravelConfig, TravelRecord, TravelStage, eq4_series, spline_series
from scenarios.format.schema import Scenario
from scenarios.format.timeline import Timeline
from scenarios.judging.judge import split_phases

SETTLE_S = 3.0
"""Slip RMSE is measured after this long into the moving part."""


def travel_config(options) -> TravelConfig:
    """TravelConfig from the scenario's [estimator] options."""
    return TravelConfig(matcher=str(options.get("matcher", "dense")),
                        eq4_lines=int(options.get("eq4_lines", 20)))


def run_travel(results, tl: Timeline, config: TravelConfig) -> list[TravelRecord]:
    """The travel stage over a run's line results (reference map from the standing lines)."""
    ref, moving = split_phases(results, tl)
    return TravelStage(ref, config).run(moving)


def _first_after(t: np.ndarray, values: np.ndarray, threshold: float) -> float:
    """First time the values reach the threshold (inf if never)."""
    hit = np.flatnonzero(values >= threshold)
    return float(t[hit[0]]) if hit.size else math.inf


def slip_metrics(records: list[TravelRecord], rover: dict, tl: Timeline,
                 config: TravelConfig) -> tuple[dict, dict]:
    """Slip, alarm and travel metrics against the truth, and the per-line arrays."""
    t = np.array([r.t_s for r in records])
    true = np.interp(t, rover["t"], rover["slip_profile"])
    fwd = np.interp(t, rover["t"], rover["forward_m"])
    est = np.array([r.slip.slip for r in records])
    y = np.array([r.travel.y_m for r in records])
    ok = np.array([r.travel.valid for r in records])
    settled = t >= tl.move_start_s + SETTLE_S
    err = (est - true)[settled]
    alarms = [a for r in records for a in r.alarms]
    rt, rs = rover["t"], rover["slip_profile"]
    acfg = config.alarm
    quiet_until = _first_after(rt, rs, acfg.caution - acfg.hysteresis)
    metrics = {
        "slip_rmse": float(np.sqrt(np.nanmean(err**2))) if np.isfinite(err).any() else math.nan,
        "slip_valid_fraction": float(np.isfinite(est).mean()) if len(est) else 0.0,
        "false_alarms": sum(1 for a in alarms if a.level > Level.NONE and a.t_s < quiet_until),
        "travel_rmse_mm": float(np.sqrt(np.mean((y - fwd)[ok] ** 2)) * 1e3) if ok.any() else math.nan,
        "travel_valid_fraction": float(ok.mean()) if len(ok) else 0.0,
    }
    for name, level in (("warning", Level.WARNING), ("stuck", Level.STUCK)):
        t_true = _first_after(rt, rs, acfg.threshold(level))
        raised = [a.t_s for a in alarms if a.level >= level]
        metrics[f"{name}_delay_s"] = raised[0] - t_true if raised and math.isfinite(t_true) else math.inf
    arrays = {"slip_t_s": t, "slip_true": true, "slip_filter": est,
              "slip_eq4": eq4_series(records, config.eq4_lines),
              "slip_spline": spline_series(records, config.spline_knot_s),
              "travel_y_m": y, "travel_true_m": fwd, "travel_valid": ok}
    return metrics, arrays


def slip_stage(scn: Scenario, results: list, truth, tl: Timeline) -> tuple[dict, dict]:
    """The travel stage and its metrics for a scenario with ``[estimator] slip = true``."""
    cfg = travel_config(scn.estimator)
    return slip_metrics(run_travel(results, tl, cfg), truth.channel("rover"), tl, cfg)
