"""Bench drives recorded once, slip filters judged on them offline: the per-line matcher output as a corpus.

The matcher's prior is its own previous estimate and the commanded travel, never the filter's state, so a
drive's per-line travel estimates do not depend on the slip filter. ``record_drive`` runs a scenario in
direct mode once and keeps, per moving line, what the filter is fed (time, position, travel, sigma,
validity, commanded travel and speed) beside the truth (position along the track, slip, whether the
wheels turn). ``replay`` feeds any slip filter and alarm configuration through the travel stage's own
slip-and-alarm step (estimator.slip.travel.SlipWatch) and judges it with the operator's event metrics,
in a fraction of a second per drive. Corpora are written with numpy's .npz, outside the repository.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from estimator.errors import ConfigError
from estimator.slip.travel import SlipWatch, TravelConfig
from estimator.slip.travel_estimate import TravelEstimate
from scenarios.format.schema import Scenario
from scenarios.judging.slip_events import Truth, event_metrics, settle_start, truth_from_log

SETTLE_S = 3.0
"""As the bench judge: slip RMSE after this long into the moving part."""
LINE_FIELDS = ("t_s", "y_m", "d_m", "sigma_m", "valid", "d_cmd_m", "v_cmd_mps", "true_y_m", "true_slip")
TRUTH_FIELDS = ("truth_t_s", "truth_slip", "truth_driving")


def drive_scenario(name: str, seed: int, speed_m_s: float | None = None,
                   duration_s: float | None = None, no_slip: bool = False) -> Scenario:
    """A library scenario in direct mode on the terrain of ``seed``; maybe another speed, length, no slip."""
    from scenarios.format.loader import load_scenario

    scn = load_scenario(name, mode="direct").with_overrides(seed=seed)
    if speed_m_s is not None:
        scn = dataclasses.replace(scn, rover=dataclasses.replace(scn.rover, speed_m_s=speed_m_s))
    if duration_s is not None:
        scn = dataclasses.replace(scn, duration_s=duration_s)
    if no_slip:
        scn = dataclasses.replace(scn, slip=dataclasses.replace(scn.slip, profile=()))
    return scn


def simulate_drive(scn: Scenario):
    """Simulate a scenario once in direct mode: the run (its bench closed), the truth's rover channel and
    the moving part's start (s)."""
    from scenarios.runners.direct import simulate_run

    run = simulate_run(scn)
    try:
        return run, run.bench.world.truth.channel("rover"), float(run.bench.timeline.move_start_s)
    finally:
        run.bench.close()


def record_drive(scn: Scenario) -> dict[str, np.ndarray]:
    """Simulate a scenario once (direct mode, slip stage on): the per-line corpus arrays and the truth."""
    run, rover, move_start = simulate_drive(scn)
    recs = run.records or []
    t = np.array([r.t_s for r in recs])
    truth = truth_from_log(rover, TravelConfig().slip_filter.v_min_mps)
    return {
        "t_s": t, "y_m": np.array([r.travel.y_m for r in recs]),
        "d_m": np.array([r.travel.d_m for r in recs]),
        "sigma_m": np.array([r.travel.sigma_m for r in recs]),
        "valid": np.array([r.travel.valid for r in recs], bool),
        "d_cmd_m": np.array([r.line_d_cmd_m for r in recs]),
        "v_cmd_mps": np.array([r.v_cmd_mps for r in recs]),
        "true_y_m": np.interp(t, rover["t"], rover["forward_m"]), "true_slip": truth.at(t),
        "truth_t_s": truth.t_s, "truth_slip": truth.slip, "truth_driving": truth.driving.astype(bool),
        "move_start_s": np.float64(move_start), "recorded_slip": np.array([r.slip.slip for r in recs]),
    }


def save(path: Path, drive: dict[str, np.ndarray], **meta) -> Path:
    """Write one drive (and its metadata: name, seed, speed...) to an .npz file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **drive, **{f"meta_{k}": np.asarray(v) for k, v in meta.items()})
    return path


def load(path: Path) -> dict:
    """Read a drive written by ``save``: arrays, and its metadata under 'meta'."""
    try:
        with np.load(path) as d:
            out = {k: d[k] for k in d.files if not k.startswith("meta_")}
            out["meta"] = {k[5:]: d[k].item() for k in d.files if k.startswith("meta_")}
    except (OSError, ValueError) as e:
        raise ConfigError(
            f"{path}: not a recorded drive (.npz written by scenarios.slip_research.corpus.save): {e}") from e
    missing = [k for k in (*LINE_FIELDS, *TRUTH_FIELDS, "move_start_s") if k not in out]
    if missing:
        raise ConfigError(f"{path}: a recorded drive needs the columns {', '.join(missing)} "
                          f"(a drive holds {', '.join((*LINE_FIELDS, *TRUTH_FIELDS, 'move_start_s'))})")
    lengths = {k: len(out[k]) for k in LINE_FIELDS}
    if len(set(lengths.values())) != 1:
        raise ConfigError(f"{path}: the per-line columns differ in length: {lengths}")
    return out


def replay(drive: dict, config: TravelConfig | None = None) -> dict:
    """The slip filter and alarms of ``config`` over a recorded drive: event metrics and per-line slip."""
    watch = SlipWatch(config or TravelConfig())
    est, sig, alarms = [], [], []
    for i, t in enumerate(drive["t_s"]):
        te = (TravelEstimate(float(t), float(drive["y_m"][i]), float(drive["d_m"][i]),
                             float(drive["sigma_m"][i]), True) if drive["valid"][i]
              else TravelEstimate.invalid(float(t), "no estimate (recorded)"))
        slip, changes = watch.update(te, float(drive["d_cmd_m"][i]), float(drive["v_cmd_mps"][i]))
        est.append(slip.slip)
        sig.append(slip.sigma)
        alarms += changes
    truth = Truth(drive["truth_t_s"], drive["truth_slip"], drive["truth_driving"])
    start = settle_start(truth, float(drive["move_start_s"]), SETTLE_S)
    est_a, sig_a = np.array(est), np.array(sig)
    metrics = event_metrics(drive["t_s"], est_a, alarms, truth, watch.alarm.config, start, sig_a)
    return {"metrics": metrics, "slip": est_a, "sigma": sig_a, "alarms": alarms}


def settled_max(drive: dict, replayed: dict) -> float:
    """The highest filtered slip after the settle time (as the no-slip campaign reports it)."""
    settled = drive["t_s"] >= float(drive["move_start_s"]) + SETTLE_S
    vals = replayed["slip"][settled]
    return float(np.nanmax(vals)) if np.isfinite(vals).any() else float("nan")
