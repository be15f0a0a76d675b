"""Slip metrics of a run: the travel/slip stage's records (estimator.slip.travel), judged on the truth.

A scenario with ``[estimator] slip = true`` (options ``matcher``, ``eq4_lines``: its travel settings are
scenarios.format.onboard.travel_config) runs the onboard's travel stage (estimator.onboard.slip_stage) in
both modes, and the judging step (scenarios.judging.onboard_run) measures its records here. The metrics
come from the truth log's "rover" channel (``slip_profile`` is the true slip ratio, ``commanded_m`` tells
when the wheels turn, ``forward_m`` the true position along the start heading). The operator's criteria
are defined in scenarios.judging.slip_events:

- ``slip_rmse``: filtered slip against the true slip on the lines where the wheels turn, after the first
  ``SETTLE_S`` (3 s), leaving out 1.5 s after each jump of the truth (and after each restart);
- ``caution_delay_s`` / ``warning_delay_s`` / ``stuck_delay_s``: the worst delay of the alarm rising after
  the true slip passes 0.3 / 0.5 / 0.9 (inf when it never comes, negative when early; ``*_rises`` count);
- ``*_clear_delay_s`` and ``alarm_clear_delay_s`` (the worst of all levels): the delay of the alarm
  clearing after the truth falls below its threshold - hysteresis;
- ``false_alarms``: alarm rises while the truth stayed below that threshold - hysteresis for 2 s before;
  ``false_cautions`` / ``false_warnings`` / ``false_stuck`` count them by the level they rose to;
- ``warning_delay_m`` / ``stuck_delay_m``: the same rises' worst delay in commanded travel (m);
- ``oracle_warning_delay_m`` / ``oracle_stuck_delay_m``: the delays of the best detector for the run's own
  lines at the onboard's false-alarm rate (scenarios.judging.slip_oracle), ``oracle_line_noise_mm`` the
  per-line travel noise it is told;
- ``travel_rmse_mm``, ``travel_valid_fraction``: per-line position against the truth.
"""

from __future__ import annotations

import math

import numpy as np

from estimator.slip.travel import TravelConfig, TravelRecord, eq4_series, spline_series
from scenarios.format.timeline import Timeline
from scenarios.judging.slip_events import event_metrics, settle_start, truth_from_log
from scenarios.judging.slip_oracle import Lines, oracle_metrics

SETTLE_S = 3.0
"""Slip RMSE is measured after this long into the moving part (from when the wheels first turn)."""


def slip_metrics(records: list[TravelRecord], rover: dict, tl: Timeline,
                 config: TravelConfig) -> tuple[dict, dict]:
    """Slip, alarm and travel metrics against the truth, and the per-line arrays."""
    t = np.array([r.t_s for r in records])
    truth = truth_from_log(rover, config.slip_filter.v_min_mps)
    true = truth.at(t)
    fwd = np.interp(t, rover["t"], rover["forward_m"])
    est = np.array([r.slip.slip for r in records])
    y = np.array([r.travel.y_m for r in records])
    ok = np.array([r.travel.valid for r in records])
    sigma = np.array([r.slip.sigma for r in records])
    alarms = [a for r in records for a in r.alarms]
    start_s = settle_start(truth, tl.move_start_s, SETTLE_S)
    metrics = event_metrics(t, est, alarms, truth, config.alarm, start_s, sigma)
    lines = Lines.of(t, [r.travel.d_m for r in records], [r.d_cmd_m for r in records], ok)
    metrics.update(oracle_metrics(lines, truth, alarms, config.alarm))
    metrics.update({
        "slip_valid_fraction": float(np.isfinite(est).mean()) if len(est) else 0.0,
        "travel_rmse_mm": float(np.sqrt(np.mean((y - fwd)[ok] ** 2)) * 1e3) if ok.any() else math.nan,
        "travel_valid_fraction": float(ok.mean()) if len(ok) else 0.0,
    })
    arrays = {"slip_t_s": t, "slip_true": true, "slip_filter": est,
              "slip_sigma": sigma,
              "slip_eq4": eq4_series(records, config.eq4_lines),
              "slip_spline": spline_series(records, config.spline_knot_s),
              "travel_y_m": y, "travel_true_m": fwd, "travel_valid": ok}
    return metrics, arrays
