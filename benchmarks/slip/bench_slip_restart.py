"""Per-line travel and the slip filter around a restart from a stand, against the simulator's truth. JSON.

Each terrain seed runs a history with stands (``slip_stop_go`` by default) once in direct mode, at an LRF
preset (``datasheet`` by default) and speed (2 cm/s), as benchmarks/slip/bench_slip_roc.py does. Per drive,
against the rover's true position:

- ``travel``: each valid line's travel error (its travel less the true travel since the previous valid
  line), RMSE and mean (mm), in the 3 s after each restart from a stand of at least 1 s and elsewhere
  (wheels turning, 3 s after the start of the moving part);
- ``windows``: the lines' own slip over 2 s (weighted least squares of their positions on the commanded
  travel, as the filter's consistency window) less the truth's, for the window starting at each restart
  and for every other window of turning wheels (none within 3 s of a restart), pooled by the phase of the
  window's start in the tilt nod (the restarts are at one nod phase on every terrain);
- ``white``: the slip filter and alarms (estimator.slip.travel.SlipWatch) fed the true positions with white
  errors of each line's own sigma (20 draws): the drives whose filter raises a stuck alarm within 5 s of a
  restart, with per-line travel that is by construction unbiased;
- ``alarms``: the run's own alarms.

    .venv/bin/python benchmarks/slip/bench_slip_restart.py --seeds 8 9
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

SETTLE_S = 3.0
AFTER_S = 3.0
WINDOW_S = 2.0
STAND_S = 1.0
FLOOR_M = 0.0015
"""Added in quadrature to each line's sigma in the window fits (about the filter's measured floor)."""
PHASE_BINS = 10
DRAWS = 20


def drive(name: str, seed: int, speed_m_s: float, preset: str) -> dict:
    """One run in direct mode: per-line arrays (time, tilt, position, travel, sigma, valid, commanded travel
    and speed, true position) and the run's alarms."""
    from scenarios.format.loader import parse_scenario, read_scenario
    from scenarios.slip_research.corpus import simulate_drive

    data, source = read_scenario(name)
    data.setdefault("rover", {})["speed_m_s"] = speed_m_s
    data.setdefault("lrf", {})["preset"] = preset
    run, rover, move_start = simulate_drive(parse_scenario(data, source, seed=seed, mode="direct"))
    recs = run.records or []
    tilt = {r.t_s: r.tilt_rad for r in run.results}
    t = np.array([r.t_s for r in recs])
    return {"t": t, "tilt": np.array([tilt.get(x, np.nan) for x in t]),
            "y": np.array([r.travel.y_m for r in recs]), "d": np.array([r.travel.d_m for r in recs]),
            "sigma": np.array([r.travel.sigma_m for r in recs]),
            "ok": np.array([r.travel.valid for r in recs], bool),
            "dc": np.array([r.line_d_cmd_m for r in recs]), "v": np.array([r.v_cmd_mps for r in recs]),
            "true_y": np.interp(t, rover["t"], rover["forward_m"]), "move_start_s": float(move_start),
            "alarms": [[round(a.t_s, 2), a.level.name.lower(), round(a.value, 3)]
                       for r in recs for a in r.alarms]}


def restarts(d: dict, v_min_mps: float) -> tuple[np.ndarray, list[float]]:
    """Lines whose wheels turn, and the restart times after stands of at least STAND_S."""
    t = d["t"]
    turning = d["dc"] > v_min_mps * np.gradient(t)
    out, stood = [], 0.0
    for i in range(1, len(t)):
        if not turning[i]:
            stood += t[i] - t[i - 1]
            continue
        if stood >= STAND_S:
            out.append(float(t[i]))
        stood = 0.0
    return turning, out


def travel_errors(d: dict, turning: np.ndarray, starts: list[float]) -> dict:
    """Per-line travel error (mm) after restarts and elsewhere: lines, RMSE, mean."""
    t, ok = d["t"], d["ok"]
    prev = np.full(len(t), np.nan)
    last = np.nan
    for i in range(len(t)):
        prev[i] = last
        last = d["true_y"][i] if ok[i] else last
    err = (d["d"] - (d["true_y"] - prev)) * 1e3
    after = np.zeros(len(t), bool)
    for s in starts:
        after |= (t >= s) & (t < s + AFTER_S)
    use = ok & turning & np.isfinite(err) & (t >= d["move_start_s"] + SETTLE_S)
    return {k: _stats(err[use & m]) for k, m in (("after_restart", after), ("elsewhere", ~after))}


def _stats(e: np.ndarray) -> dict:
    return {"lines": int(e.size), "rmse_mm": _r(np.sqrt(np.mean(e**2))) if e.size else None,
            "mean_mm": _r(np.mean(e)) if e.size else None}


def _r(x: float) -> float:
    return round(float(x), 3)


def window_error(d: dict, turning: np.ndarray, a: float) -> float | None:
    """The lines' weighted least-squares slip over [a, a + WINDOW_S) less the truth's (None: too few)."""
    t = d["t"]
    win = (t >= a) & (t < a + WINDOW_S)
    m = d["ok"] & win
    if t[-1] < a + WINDOW_S or not turning[win].all() or m.sum() < 20:
        return None
    c = np.cumsum(d["dc"])[m]
    w = np.sqrt(1.0 / (d["sigma"][m] ** 2 + FLOOR_M**2))
    a_mat = np.stack([np.ones(c.size), c], 1) * w[:, None]
    est = np.linalg.lstsq(a_mat, d["y"][m] * w, rcond=None)[0][1]
    true = np.linalg.lstsq(a_mat, d["true_y"][m] * w, rcond=None)[0][1]
    return float(true - est)  # slip = 1 - slope


def nod_phase(d: dict) -> tuple[float, float]:
    """The nod's period (s) and the time of its first lowest tilt."""
    t, g = d["t"], d["tilt"]
    low = t[1:-1][(g[1:-1] < g[:-2]) & (g[1:-1] <= g[2:])]
    return float(np.median(np.diff(low))), float(low[0])


def windows(d: dict, turning: np.ndarray, starts: list[float]) -> tuple[list, list]:
    """(restart time, its nod phase, its window error) per restart; (phase, error) of the other windows."""
    period, t0 = nod_phase(d)
    at = [(s, _r(((s - t0) / period) % 1.0), window_error(d, turning, s)) for s in starts]
    other = []
    for a in d["t"][d["t"] >= d["move_start_s"] + SETTLE_S]:
        if any(s - AFTER_S <= a <= s + WINDOW_S for s in starts):
            continue
        e = window_error(d, turning, float(a))
        if e is not None:
            other.append((((a - t0) / period) % 1.0, e))
    return [(round(s, 2), p, None if e is None else _r(e)) for s, p, e in at], other


def white_stuck(d: dict, starts: list[float]) -> int:
    """Draws (of DRAWS) in which the filter fed the truth plus white errors of each line's sigma raises a
    stuck alarm within 5 s of a restart."""
    from estimator.slip.alarms import Level
    from estimator.slip.travel import SlipWatch, TravelConfig
    from estimator.slip.travel_estimate import TravelEstimate

    hits = 0
    for draw in range(DRAWS):
        rng = np.random.default_rng(draw)
        watch, prev, stuck = SlipWatch(TravelConfig()), None, False
        for i, t in enumerate(d["t"]):
            est = TravelEstimate.invalid(float(t), "no estimate (recorded)")
            if d["ok"][i]:
                sigma = float(d["sigma"][i])
                y = float(d["true_y"][i] + rng.normal(0.0, sigma))
                est = TravelEstimate(float(t), y, 0.0 if prev is None else y - prev, sigma, True)
                prev = y
            _, changes = watch.update(est, float(d["dc"][i]), float(d["v"][i]))
            stuck |= any(a.level == Level.STUCK and any(0 <= a.t_s - s <= 5.0 for s in starts)
                         for a in changes)
        hits += stuck
    return hits


def main() -> None:
    """Run the seeds one after the other and print the measurements as JSON."""
    from estimator.slip.filter import SlipFilterConfig

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--history", default="slip_stop_go")
    ap.add_argument("--seeds", nargs="+", type=int, default=[8, 9])
    ap.add_argument("--speed-cm-s", type=float, default=2.0)
    ap.add_argument("--preset", default="datasheet", choices=["datasheet", "ideal"])
    a = ap.parse_args()
    v_min = SlipFilterConfig().v_min_mps
    t0 = time.perf_counter()
    runs, pooled = [], []
    for seed in a.seeds:
        d = drive(a.history, seed, a.speed_cm_s / 100, a.preset)
        turning, starts = restarts(d, v_min)
        at, other = windows(d, turning, starts)
        pooled += other
        runs.append({"seed": seed, "valid_lines": int(d["ok"].sum()), "lines": int(d["ok"].size),
                     "travel": travel_errors(d, turning, starts), "restart_windows": at,
                     "white_stuck_draws": white_stuck(d, starts), "alarms": d["alarms"]})
    ph = np.array(pooled).reshape(-1, 2)
    by_phase = []
    for k in range(PHASE_BINS):
        m = (ph[:, 0] >= k / PHASE_BINS) & (ph[:, 0] < (k + 1) / PHASE_BINS)
        e = ph[m, 1]
        by_phase.append({"phase": [k / PHASE_BINS, (k + 1) / PHASE_BINS], "windows": int(m.sum()),
                         "mean": _r(e.mean()) if e.size else None,
                         "rms": _r(np.sqrt(np.mean(e**2))) if e.size else None})
    print(json.dumps({"benchmark": "slip_restart", "history": a.history, "preset": a.preset,
                      "speed_cm_s": a.speed_cm_s,
                      "wall_s": round(time.perf_counter() - t0, 1), "runs": runs,
                      "other_windows_by_nod_phase": by_phase}, indent=1))


if __name__ == "__main__":
    main()
