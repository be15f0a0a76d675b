"""Per-line travel error against the distance driven since the reference sweep, with and without resweeps.

Every (source, terrain seed, ``--resweep-m`` value) runs in direct mode (Dask LocalCluster, one process per
worker): a source is a library slip history (run at ``--speed-cm-s``) or a scenario file (its own speed).
A value above 0 adds the onboard's ``[slip] resweep_after_m`` (a new standing reference sweep once the
matched travel since the last one reaches it; docs/onboard.md), 0 is the onboard's default (never).

Each run gives:

- ``bins``: the per-line position error (the travel stage's ``y_m`` against the true forward position since
  the reference sweep of that line's map), RMS in mm per ``--bin-m`` of true distance since that sweep, with
  the lines' count and median matcher sigma (valid lines only);
- ``end_rms_mm``: the same over the last 10 s of lines;
- the judged slip metrics (``slip_rmse``, false alarms by level, warning and stuck delays in commanded
  travel and the oracle's) of scenarios.judging.slip_metrics, from the scenario's nominal move start (the
  run's own timeline holds only its last reference sweep); its ``travel_rmse_mm`` is left out (it is
  measured from the start);
- the first stuck alarm's time and the resweeps the onboard took (line time, matched travel).

Each finished run is a JSON part in ``--out`` (resumed). Prints every part's summary as JSON.

    .venv/bin/python benchmarks/slip/bench_resweep.py --histories slip_constant slip_oscillation \
        --seeds 0 1 --speed-cm-s 5 --resweep-m 0 0.8 --workers 2 --out /tmp/resweep
    .venv/bin/python benchmarks/slip/bench_resweep.py --files blocked_rover.toml --seeds 400 \
        --resweep-m 0 1.0 --out /tmp/resweep
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_slip_roc as roc  # the ROC benchmark beside this file: its Dask runner

KEEP = ("slip_rmse", "false_cautions", "false_warnings", "false_stuck", "warning_delay_m", "stuck_delay_m",
        "oracle_warning_delay_m", "oracle_stuck_delay_m", "warning_delay_s", "stuck_delay_s", "stuck_rises")
"""The judged metrics each part keeps."""
END_S = 10.0
"""The end of the drive whose lines give ``end_rms_mm``."""


def run_one(source: str, seed: int, speed_m_s: float | None, resweep_m: float, bin_m: float) -> dict:
    """One run in direct mode: per-line error by distance since the sweep, judged metrics, resweeps."""
    from scenarios.format.loader import parse_scenario, read_scenario
    from scenarios.format.onboard import travel_config
    from scenarios.format.timeline import timeline_of
    from scenarios.judging.slip_metrics import slip_metrics
    from scenarios.runners.direct import simulate_run
    from scenarios.runners.onboard_plan import slip_tables

    data, src = read_scenario(source)
    if speed_m_s is not None:
        data.setdefault("rover", {})["speed_m_s"] = speed_m_s
    scn = parse_scenario(data, src, seed=seed, mode="direct")
    tables = None
    if resweep_m > 0:
        tables = {"slip": {**slip_tables(scn)["slip"], "resweep_after_m": resweep_m}}
    t0 = time.perf_counter()
    direct = simulate_run(scn, onboard_tables=tables)
    try:
        rover = direct.bench.world.truth.channel("rover")
    finally:
        direct.bench.close()
    records = direct.output.records or []
    resweeps = direct.onboard.get("resweeps", [])
    metrics, _ = slip_metrics(records, rover, timeline_of(scn), travel_config(scn.estimator))
    stuck = [a.t_s for r in records for a in r.alarms if a.level.name == "STUCK"]
    return {"source": Path(source).stem, "seed": seed, "speed_m_s": speed_m_s, "resweep_m": resweep_m,
            "wall_s": time.perf_counter() - t0, "metrics": {k: roc._num(metrics.get(k)) for k in KEEP},
            "first_stuck_s": stuck[0] if stuck else None, "resweeps": resweeps,
            **line_errors(records, rover, resweeps, bin_m)}


def line_errors(records: list, rover: dict, resweeps: list[dict], bin_m: float) -> dict:
    """Per-line error against the true distance since each line's reference sweep, binned; the end's RMS."""
    t = np.array([r.t_s for r in records])
    y = np.array([r.travel.y_m for r in records])
    sig = np.array([r.travel.sigma_m for r in records])
    ok = np.array([bool(r.travel.valid) for r in records]) & np.isfinite(y)
    fwd_t, fwd = np.asarray(rover["t"], float), np.asarray(rover["forward_m"], float)
    starts = [float(s["commanded_s"]) for s in resweeps]  # the wheels stop there; the sweep follows
    at_ref = np.array([0.0] + [float(np.interp(s + 2.0, fwd_t, fwd)) for s in starts])
    seg = np.searchsorted(np.asarray(starts), t)
    since = np.interp(t, fwd_t, fwd) - at_ref[seg]
    err_mm = (y - since) * 1e3
    bins = []
    for lo in np.arange(0.0, float(np.nanmax(since[ok])) + bin_m if ok.any() else 0.0, bin_m):
        m = ok & (since >= lo) & (since < lo + bin_m)
        if m.sum() >= 5:
            bins.append({"from_m": round(float(lo), 3), "lines": int(m.sum()),
                         "rms_mm": float(np.sqrt(np.mean(err_mm[m] ** 2))),
                         "sigma_mm": float(np.median(sig[m]) * 1e3)})
    end = ok & (t >= t.max() - END_S) if len(t) else ok
    return {"bins": bins, "end_rms_mm": float(np.sqrt(np.mean(err_mm[end] ** 2))) if end.any() else math.nan,
            "end_since_m": float(np.median(since[end])) if end.any() else math.nan,
            "valid_share": float(ok.mean()) if len(ok) else math.nan}


def part_name(source: str, seed: int, speed_m_s: float | None, resweep_m: float, bin_m: float) -> str:
    """The JSON part of one run."""
    speed = "own" if speed_m_s is None else f"{speed_m_s * 100:g}"
    return f"{Path(source).stem}__s{seed}__v{speed}__r{resweep_m:g}__b{bin_m:g}.json"


def main() -> None:
    """Parse options, run the missing runs on Dask, print each part's summary as JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--histories", nargs="*", default=[])
    ap.add_argument("--files", nargs="*", default=[], help="scenario files, run at their own speed")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    ap.add_argument("--speed-cm-s", type=float, default=5.0, help="the histories' speed")
    ap.add_argument("--resweep-m", nargs="+", type=float, default=[0.0], help="0: the default (never)")
    ap.add_argument("--bin-m", type=float, default=0.2)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("out/bench_resweep"))
    a = ap.parse_args()
    sources = [(h, a.speed_cm_s / 100) for h in a.histories]
    sources += [(str(Path(f).resolve()), None) for f in a.files]
    grid = [(src, s, v, r, a.bin_m) for r in a.resweep_m for src, v in sources for s in a.seeds]
    a.out.mkdir(parents=True, exist_ok=True)
    todo = [g for g in grid if not (a.out / part_name(*g)).exists()]
    t0 = time.perf_counter()
    if todo:
        roc.run_on_dask(todo, a.out, a.workers, run_one, part_name)
    rows = [json.loads((a.out / part_name(*g)).read_text()) for g in grid if (a.out / part_name(*g)).exists()]
    print(json.dumps({"benchmark": "resweep", "grid_runs": len(grid), "ran": len(todo),
                      "wall_s": round(time.perf_counter() - t0, 1), "runs": rows}, indent=1))


if __name__ == "__main__":
    main()
