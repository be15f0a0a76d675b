"""Slip metrics of a run: the travel/slip stage (estimator.travel) over the line results, judged on the truth.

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

from estimator.alarms import Level
from estimator.errors import ConfigError
from estimator.travel import TravelConfig, TravelRecord, TravelStage, eq4_series, spline_series
from scenarios.judge import split_phases
from scenarios.schema import Scenario
from scenarios.setup_world import Timeline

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


def simulate_travel(scn: Scenario) -> tuple[list[TravelRecord], dict, dict, Timeline]:
    """Simulate a scenario in direct mode and run its travel stage: records, metrics, arrays, timeline."""
    from scenarios.runner_direct import simulate

    bench, results, _ = simulate(scn)
    try:
        cfg = travel_config(scn.estimator)
        records = run_travel(results, bench.timeline, cfg)
        metrics, arrays = slip_metrics(records, bench.world.truth.channel("rover"), bench.timeline, cfg)
    finally:
        bench.close()
    return records, metrics, arrays, bench.timeline


def no_slip_scenario(seed: int, duration_s: float = 60.0) -> Scenario:
    """slip_ramp without slip on the random terrain of ``seed``, driving for duration_s (direct mode)."""
    import dataclasses

    from scenarios.loader import load_scenario

    scn = load_scenario("slip_ramp", mode="direct").with_overrides(seed=seed)
    return dataclasses.replace(scn, duration_s=duration_s, slip=dataclasses.replace(scn.slip, profile=()))


def no_slip_campaign(runs: int = 10, duration_s: float = 60.0, seed0: int = 100) -> dict:
    """False alarms over ``runs`` no-slip drives on random terrains (seeds seed0..): counts and worst slip."""
    per_run = []
    for k in range(runs):
        records, metrics, arrays, tl = simulate_travel(no_slip_scenario(seed0 + k, duration_s))
        alarms = [a for r in records for a in r.alarms if a.level > Level.NONE]
        settled = arrays["slip_t_s"] >= tl.move_start_s + SETTLE_S
        per_run.append({"seed": seed0 + k, "alarms": len(alarms), "lines": len(records),
                        "max_slip_after_settle": float(np.nanmax(arrays["slip_filter"][settled])),
                        "slip_rmse": metrics["slip_rmse"], "travel_rmse_mm": metrics["travel_rmse_mm"],
                        "travel_valid_fraction": metrics["travel_valid_fraction"]})
    return {"runs": runs, "duration_s": duration_s, "false_alarms": sum(r["alarms"] for r in per_run),
            "runs_with_alarm": sum(r["alarms"] > 0 for r in per_run), "per_run": per_run}


SWEEP_METRICS = ("slip_rmse", "warning_delay_s", "stuck_delay_s", "false_alarms", "travel_rmse_mm")
"""The slip_ramp metrics a seed sweep reports per seed."""


def slip_ramp_sweep(seeds: list[int]) -> dict:
    """slip_ramp (direct mode) on the terrain of each seed, judged by the scenario's own slip criteria.

    Per seed the metrics and which criteria pass; over the seeds, how many pass each criterion and the
    median and worst value of each metric.
    """
    from scenarios.criteria import evaluate_all
    from scenarios.loader import load_scenario

    if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise ConfigError(f"slip_ramp_sweep seeds={seeds!r}: must be a non-empty list of integers")
    per_seed = []
    for seed in seeds:
        scn = load_scenario("slip_ramp", mode="direct").with_overrides(seed=seed)
        _, metrics, _, _ = simulate_travel(scn)
        crits = [c for c in scn.criteria if c.metric in metrics]
        judged = {r.metric: r.passed for r in evaluate_all(crits, metrics)}
        per_seed.append({"seed": seed, **{k: metrics[k] for k in SWEEP_METRICS}, "passed": judged})
    return {"seeds": list(seeds), "per_seed": per_seed, "passing": _passing(per_seed),
            "summary": {k: _spread([r[k] for r in per_seed]) for k in SWEEP_METRICS}}


def _passing(per_seed: list[dict]) -> dict[str, int]:
    """Number of seeds passing each criterion, and all of them."""
    names = sorted({m for r in per_seed for m in r["passed"]})
    out = {m: sum(r["passed"].get(m, False) for r in per_seed) for m in names}
    out["all"] = sum(all(r["passed"].values()) for r in per_seed)
    return out


def _spread(values: list[float]) -> dict[str, float]:
    """Median and worst (largest |value|) of a metric over the seeds."""
    v = np.asarray(values, dtype=float)
    return {"median": float(np.median(v)), "worst": float(v[np.argmax(np.abs(v))])}
