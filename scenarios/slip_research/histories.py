"""The slip histories of the scenario library as a family, and the filter run over them on synthetic travel.

The histories are the library scenarios that extend ``slip_base`` (scenarios/library/slip_*.toml):
``HISTORIES`` holds each one's true slip as [t_s, s] points of the moving part and ``STOPS`` its stands,
both read from those files through the scenario loader, and ``SLIP_CHECKS`` are slip_base's criteria on
the event metrics, so nothing here repeats a file. ``random_history`` draws new members of the family
(steps, ramps of either sign, constant slip, oscillation), for checks on histories that are not in the
library. ``synthetic_run`` feeds the travel stage's filter and alarms with the true position plus white
per-line errors of a given sigma: what the error budget predicts, without the bench.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from estimator.protocols.samples import LRF_ROTATION_S
from estimator.slip.alarms import AlarmConfig
from estimator.slip.filter import SlipFilterConfig
from estimator.slip.travel import SlipWatch, TravelConfig
from estimator.slip.travel_estimate import TravelEstimate
from scenarios.format.criteria import Criterion
from scenarios.format.loader import load_scenario, read_scenario
from scenarios.format.metrics import METRICS
from scenarios.format.schema import Scenario
from scenarios.judging.slip_events import EVENT_METRICS, Truth, event_metrics
from scenarios.judging.slip_oracle import Lines, oracle_metrics
from scenarios.registry import extending

LINE_S = LRF_ROTATION_S
"""One synthetic line per LRF rotation, as the bench's."""
SETTLE_S = 3.0
BASE = "slip_base"
"""The library file every slip history extends."""


def _library_histories() -> dict[str, Scenario]:
    return {name: load_scenario(name) for name in extending(BASE)}


def _base_criteria() -> tuple[Criterion, ...]:
    """slip_base's [[criteria]] (the base is no scenario to load whole: it has no name or length)."""
    data, _ = read_scenario(BASE)
    return tuple(Criterion(**table) for table in data["criteria"])


_SCENARIOS = _library_histories()
HISTORIES: dict[str, tuple[tuple[float, float], ...]] = {
    name: scn.slip.profile for name, scn in _SCENARIOS.items()}
"""Each library history: [t_s, slip] points from the start of the moving part (its file's [slip] profile)."""
STOPS: dict[str, tuple[tuple[float, float], ...]] = {
    name: scn.rover.stops for name, scn in _SCENARIOS.items() if scn.rover.stops}
"""Stands (start, end) of the moving part, per history (its file's [rover] stops): the wheels stop and
slip is undefined."""
BASE_CRITERIA = _base_criteria()
"""The criteria every history is judged by (slip_base's)."""


def profile_at(points, t_s: np.ndarray) -> np.ndarray:
    """A piecewise-linear history at times t_s (held beyond its ends)."""
    ts, ss = zip(*points, strict=True)
    return np.interp(t_s, ts, ss)


def speed_at(stops, t_s: np.ndarray, speed_m_s: float) -> np.ndarray:
    """Commanded speed: speed_m_s except inside the stands."""
    v = np.full(np.shape(t_s), speed_m_s, dtype=float)
    for a, b in stops:
        v[(t_s >= a) & (t_s < b)] = 0.0
    return v


def random_history(rng: np.random.Generator, duration_s: float = 30.0) -> tuple[tuple[float, float], ...]:
    """A new member of the family: 0 for 3..6 s, then a chain of steps, ramps and holds within [0, 1]."""
    t, s = float(rng.uniform(3.0, 6.0)), 0.0
    pts = [(0.0, 0.0), (t, 0.0)]
    while t < duration_s:
        kind = rng.choice(["step", "ramp", "hold"])
        target = float(rng.choice([rng.uniform(0.0, 0.2), rng.uniform(0.2, 1.0)]))
        if kind == "step":
            t += LINE_S
        elif kind == "ramp":
            t += max(abs(target - s) / rng.uniform(0.03, 0.2), 1.0)
        else:
            t, target = t + float(rng.uniform(3.0, 8.0)), s
        s = target
        pts.append((t, s))
        if kind == "step":
            t += float(rng.uniform(3.0, 8.0))
            pts.append((t, s))
    return tuple(pts)


def synthetic_drive(points, sigma_m: float, seed: int, speed_m_s: float = 0.02, stops=(),
                    stated_sigma_m: float | None = None, duration_s: float | None = None) -> dict:
    """A recorded-drive dict (scenarios.slip_research.corpus) of a history with white per-line errors.

    The errors have std ``sigma_m``; each line states ``stated_sigma_m`` as its sigma (a matcher whose
    sigma is mis-scaled), or ``sigma_m`` when None (an honest one). The drive lasts ``duration_s``, or
    to the history's last point.
    """
    rng = np.random.default_rng(seed)
    end = duration_s if duration_s is not None else points[-1][0]
    fine = np.arange(0.0, end, 0.005)
    s_f, v_f = profile_at(points, fine), speed_at(stops, fine, speed_m_s)
    pos = np.r_[0.0, np.cumsum((1 - s_f[:-1]) * v_f[:-1] * np.diff(fine))]
    cmd = np.r_[0.0, np.cumsum(v_f[:-1] * np.diff(fine))]
    t = np.arange(0.0, end, LINE_S)
    stated = np.full(t.size, sigma_m if stated_sigma_m is None else stated_sigma_m)
    true_y = np.interp(t, fine, pos)
    y = true_y + rng.normal(0.0, sigma_m, t.size)
    c = np.interp(t, fine, cmd)
    d_cmd = np.r_[0.0, np.diff(c)]
    return {"t_s": t, "y_m": y, "d_m": np.r_[y[0], np.diff(y)], "sigma_m": stated,
            "valid": np.ones(t.size, bool), "d_cmd_m": d_cmd, "v_cmd_mps": np.interp(t, fine, v_f),
            "true_y_m": true_y, "true_slip": profile_at(points, t), "truth_t_s": fine, "truth_slip": s_f,
            "truth_driving": v_f > 0, "truth_commanded_m": cmd, "move_start_s": np.float64(0.0),
            "meta": {"name": "synthetic", "seed": seed, "speed_cm_s": speed_m_s * 100}}


def synthetic_run(points, sigma_m: float, seed: int, speed_m_s: float = 0.02, duration_s: float | None = None,
                  stops=(), config: SlipFilterConfig | None = None, alarm: AlarmConfig | None = None,
                  alarm_max_sigma: float = 0.15) -> dict:
    """The travel stage's filter and alarms (SlipWatch) on a history with white per-line position errors;
    the event metrics, the delays in commanded travel and the oracle's (slip_base's criteria judge all)."""
    d = synthetic_drive(points, sigma_m, seed, speed_m_s, stops, duration_s=duration_s)
    watch = SlipWatch(TravelConfig(slip_filter=config or SlipFilterConfig(), alarm=alarm or AlarmConfig(),
                                   alarm_max_sigma=alarm_max_sigma))
    est, sig, changes = [], [], []
    for i, ti in enumerate(d["t_s"]):
        out, raised = watch.update(TravelEstimate(float(ti), float(d["y_m"][i]), float(d["d_m"][i]), sigma_m,
                                                  True), float(d["d_cmd_m"][i]), float(d["v_cmd_mps"][i]))
        est.append(out.slip)
        sig.append(out.sigma)
        changes += raised
    truth = Truth(d["truth_t_s"], d["truth_slip"], d["truth_driving"], commanded_m=d["truth_commanded_m"])
    cfg = watch.alarm.config
    metrics = event_metrics(d["t_s"], np.array(est), changes, truth, cfg, SETTLE_S, np.array(sig))
    lines = Lines.of(d["t_s"], d["d_m"], d["d_cmd_m"], d["valid"])
    return metrics | oracle_metrics(lines, truth, changes, cfg)


SLIP_CHECKS: dict[str, Callable[[float], bool]] = {
    c.metric: c.holds for c in BASE_CRITERIA
    if METRICS[c.metric].needs == "slip" and not c.of and c.metric in EVENT_METRICS}
"""The library's slip criteria on a run's event metrics, by metric: slip_base's that need the slip stage and
judge one of the metrics ``event_metrics`` gives of any truth (not the delays in travel against the CUSUM
oracle, which need the run's truth log and lines: scenarios.judging.slip_oracle)."""


def slip_verdicts(metrics: dict) -> dict[str, bool]:
    """Each slip criterion's verdict on one run's event metrics."""
    return {k: bool(ok(metrics[k])) for k, ok in SLIP_CHECKS.items()}


CRITERIA = tuple(c.metric for c in BASE_CRITERIA)
"""The library's slip criteria, by metric (each history scenario judges these)."""


def history_run(name: str, seed: int, speed_m_s: float) -> dict:
    """One library history in direct mode on the terrain of ``seed`` at ``speed_m_s``: metrics, verdicts."""
    import dataclasses
    import tempfile
    from pathlib import Path

    from scenarios.format.criteria import evaluate_all
    from scenarios.runners.direct import run

    scn = load_scenario(name, mode="direct").with_overrides(seed=seed)
    scn = dataclasses.replace(scn, rover=dataclasses.replace(scn.rover, speed_m_s=speed_m_s))
    with tempfile.TemporaryDirectory() as tmp:
        metrics = run(scn, Path(tmp))["metrics"]
    crits = [c for c in scn.criteria if c.metric in CRITERIA]
    passed = {r.metric: r.passed for r in evaluate_all(crits, metrics)}
    keep = (*CRITERIA, "travel_rmse_mm", "slip_jumps", "warning_rises", "stuck_rises", "alarm_clears")
    return {"history": name, "seed": seed, "speed_m_s": speed_m_s,
            **{k: metrics.get(k) for k in keep}, "passed": passed, "all": all(passed.values())}


def pass_table(rows: list[dict]) -> dict:
    """Per speed: how many (history, seed) pairs pass each criterion and all of them, and the share."""
    out: dict = {}
    for speed in sorted({r["speed_m_s"] for r in rows}):
        sel = [r for r in rows if r["speed_m_s"] == speed]
        counts = {m: sum(r["passed"].get(m, True) for r in sel) for m in CRITERIA}
        counts["all"] = sum(r["all"] for r in sel)
        out[f"{speed:g}"] = {"pairs": len(sel), "passing": counts,
                             "share_all": counts["all"] / len(sel) if sel else float("nan")}
    return out
