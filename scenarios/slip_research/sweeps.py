"""Slip campaigns in direct mode: the no-slip false-alarm campaign and the slip_ramp seed sweep."""

from __future__ import annotations

import numpy as np

from estimator.errors import ConfigError
from estimator.slip.alarms import Level
from estimator.slip.travel import TravelRecord
from scenarios.format.onboard import travel_config
from scenarios.format.schema import Scenario
from scenarios.format.timeline import Timeline
from scenarios.judging.slip_metrics import SETTLE_S, slip_metrics


def simulate_travel(scn: Scenario) -> tuple[list[TravelRecord], dict, dict, Timeline]:
    """Simulate a scenario in direct mode (its onboard slip stage on): records, metrics, arrays, timeline."""
    from scenarios.runners.direct import simulate_run

    if not scn.estimator.slip:
        raise ConfigError(f"{scn.name}: a slip campaign needs [estimator] slip = true")
    run = simulate_run(scn)
    bench = run.bench
    try:
        cfg = travel_config(scn.estimator)
        metrics, arrays = slip_metrics(run.records, bench.world.truth.channel("rover"), bench.timeline, cfg)
    finally:
        bench.close()
    return run.records, metrics, arrays, bench.timeline


def no_slip_scenario(seed: int, duration_s: float = 60.0) -> Scenario:
    """slip_ramp without slip on the random terrain of ``seed``, driving for duration_s (direct mode)."""
    import dataclasses

    from scenarios.format.loader import load_scenario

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


SWEEP_METRICS = ("slip_rmse", "warning_delay_s", "stuck_delay_s", "false_alarms", "travel_rmse_mm",
                 "lines_lost")
"""The slip_ramp metrics a seed sweep reports per seed."""


def slip_ramp_sweep(seeds: list[int]) -> dict:
    """slip_ramp (direct mode) on the terrain of each seed, judged by every criterion of the scenario.

    Per seed the metrics and which criteria pass (a metric the run did not produce fails its criterion);
    over the seeds, how many pass each criterion and the median and worst value of each metric.
    """
    import tempfile
    from pathlib import Path

    from scenarios.format.criteria import evaluate_all
    from scenarios.format.loader import load_scenario
    from scenarios.runners.direct import run

    if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise ConfigError(f"slip_ramp_sweep seeds={seeds!r}: must be a non-empty list of integers")
    per_seed = []
    for seed in seeds:
        scn = load_scenario("slip_ramp", mode="direct").with_overrides(seed=seed)
        with tempfile.TemporaryDirectory(prefix="slip-sweep-") as tmp:
            metrics = run(scn, Path(tmp))["metrics"]
        judged: dict[str, bool] = {}
        for r in evaluate_all(scn.criteria, metrics):  # two criteria on one metric: both must pass
            judged[r.metric] = judged.get(r.metric, True) and r.passed
        per_seed.append({"seed": seed, **{k: metrics.get(k) for k in SWEEP_METRICS}, "passed": judged})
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
