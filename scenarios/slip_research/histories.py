"""The slip histories of the scenario library as a family, and the filter run over them on synthetic travel.

``HISTORIES`` holds each history as [t_s, s] points of the moving part (the scenario files use the same
tables), and ``STOPS`` the stands of the stop-and-go history. ``random_history`` draws new members of
the family (steps, ramps of either sign, constant slip, oscillation), for checks on histories that are
not in the library. ``synthetic_run`` feeds the travel stage's filter and alarms with the true position
plus white per-line errors of a given sigma: what the error budget predicts, without the bench.
"""

from __future__ import annotations

import math

import numpy as np

from estimator.protocols.samples import LRF_ROTATION_S
from estimator.slip.alarms import AlarmConfig
from estimator.slip.filter import SlipFilterConfig
from estimator.slip.travel import SlipWatch, TravelConfig
from estimator.slip.travel_estimate import TravelEstimate
from scenarios.judging.slip_events import Truth, event_metrics

LINE_S = LRF_ROTATION_S
"""One synthetic line per LRF rotation, as the bench's."""
SETTLE_S = 3.0

HISTORIES: dict[str, tuple[tuple[float, float], ...]] = {
    "slip_ramp": ((0.0, 0.0), (5.0, 0.0), (25.0, 1.0), (30.0, 1.0)),
    "slip_steps": ((0.0, 0.0), (5.0, 0.0), (5.05, 0.6), (12.0, 0.6), (12.05, 0.1), (18.0, 0.1),
                   (28.0, 1.0), (32.0, 1.0)),
    "slip_stuck_release": ((0.0, 0.0), (5.0, 0.0), (5.05, 0.95), (13.0, 0.95), (13.05, 0.0), (20.0, 0.0)),
    "slip_ramp_down": ((0.0, 0.0), (4.0, 0.0), (4.05, 1.0), (9.0, 1.0), (24.0, 0.0), (28.0, 0.0)),
    "slip_constant": ((0.0, 0.4), (30.0, 0.4)),
    "slip_oscillation": tuple((float(t), round(0.4 - 0.35 * math.cos(math.pi * max(t - 4.0, 0.0) / 8), 3))
                              for t in np.arange(0.0, 36.5, 0.5)),
    "slip_stop_go": ((0.0, 0.0), (8.0, 0.0), (8.05, 0.7), (20.0, 0.7), (20.05, 0.2), (30.0, 0.2)),
}
"""Each library history: [t_s, slip] points from the start of the moving part."""
STOPS: dict[str, tuple[tuple[float, float], ...]] = {"slip_stop_go": ((12.0, 15.0), (24.0, 26.0))}
"""Stands (start, end) of the moving part, per history: the wheels stop and slip is undefined."""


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
            "truth_driving": v_f > 0, "move_start_s": np.float64(0.0),
            "meta": {"name": "synthetic", "seed": seed, "speed_cm_s": speed_m_s * 100}}


def synthetic_run(points, sigma_m: float, seed: int, speed_m_s: float = 0.02, duration_s: float | None = None,
                  stops=(), config: SlipFilterConfig | None = None, alarm: AlarmConfig | None = None,
                  alarm_max_sigma: float = 0.15) -> dict:
    """The travel stage's filter and alarms (SlipWatch) on a history with white per-line position errors;
    the event metrics."""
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
    truth = Truth(d["truth_t_s"], d["truth_slip"], d["truth_driving"])
    return event_metrics(d["t_s"], np.array(est), changes, truth, watch.alarm.config, SETTLE_S, np.array(sig))




SLIP_CHECKS = {"slip_rmse": lambda v: v <= 0.05, "warning_delay_s": lambda v: -0.5 <= v <= 1.0,
               "stuck_delay_s": lambda v: -0.5 <= v <= 1.5, "alarm_clear_delay_s": lambda v: v <= 2.0,
               "false_alarms": lambda v: v == 0}
"""The library's slip criteria on a run's event metrics (as its scenario files state them)."""


def slip_verdicts(metrics: dict) -> dict[str, bool]:
    """Each slip criterion's verdict on one run's event metrics."""
    return {k: bool(ok(metrics[k])) for k, ok in SLIP_CHECKS.items()}


CRITERIA = ("slip_rmse", "warning_delay_s", "stuck_delay_s", "alarm_clear_delay_s", "false_alarms",
            "lines_lost", "compensated_truth_error_mm")
"""The library's slip criteria, by metric (each history scenario judges these)."""


def history_run(name: str, seed: int, speed_m_s: float) -> dict:
    """One library history in direct mode on the terrain of ``seed`` at ``speed_m_s``: metrics, verdicts."""
    import dataclasses
    import tempfile
    from pathlib import Path

    from scenarios.format.criteria import evaluate_all
    from scenarios.format.loader import load_scenario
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
