"""The tilt chosen for the slip: the slip alarms' ROC and the map's coverage with and without the schedule.

Every (history, terrain seed) of the library's slip histories runs twice in direct mode (Dask LocalCluster,
one process per worker): with the plan's nod (35..50 deg, the histories' own) and with the onboard's
``[tilt_schedule]`` on (the nod narrowed to the near range while the stuck risk is at ``--narrow-at`` or
above; estimator/onboard/tilt_schedule.py). Each run gives the judged slip metrics (false cautions, warnings
and stuck alarms, warning_delay_m, stuck_delay_m and the oracle's, slip_rmse), the ROC events of
benchmarks/slip/bench_slip_roc.py (``events_of``, pooled by its ``pooled``), the tilt of its moving lines
(the share narrow) and the map's coverage:

- ``coverage``: the share of the paper's region (X -1.3..0.8 m, Y 1..3 m of the start-level frame, where
  the project measures its map: ``compensated_mesh_points``) whose 5 cm cells hold a moving point of the
  reconstruction (placed by the slip stage);
- ``look_ahead_m``: the mean distance ahead of the rover at which the moving lines meet the ground (the
  median Y of each line's points about its pose).

Each finished run is a JSON part in ``--out`` (resumed: only the missing runs run). Prints the comparison as
JSON; ``--table`` writes it as Markdown.

    .venv/bin/python benchmarks/slip/bench_tilt_schedule.py --seeds 0 1 --workers 2 --table out/tilt.md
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
import bench_slip_roc as roc  # the ROC benchmark beside this file: its events and pooling

VARIANTS = ("plan", "schedule")
"""The plan's nod alone, and with the tilt schedule on."""
CELL_M = 0.05
"""Side of the coverage cells."""
KEEP = ("slip_rmse", "false_cautions", "false_warnings", "false_stuck", "warning_delay_m", "stuck_delay_m",
        "oracle_warning_delay_m", "oracle_stuck_delay_m", "oracle_line_noise_mm", "travel_rmse_mm",
        "compensated_truth_error_mm", "compensated_mesh_error_mm", "compensated_mesh_points", "lines_lost")


def schedule_table(near: tuple[float, float], narrow_at: str, min_hold_s: float,
                   widen_after_s: float) -> dict:
    """The onboard's [tilt_schedule] table of the schedule variant."""
    return {"enabled": True, "near_start_deg": near[0], "near_end_deg": near[1], "narrow_at": narrow_at,
            "min_hold_s": min_hold_s, "widen_after_s": widen_after_s}


def coverage(moving: list, cell_m: float = CELL_M) -> float:
    """Share of the paper's region's cells holding a moving point of the reconstruction."""
    from estimator.geometry.region import PAPER_REGION as R

    nx, ny = round((R.x_max - R.x_min) / cell_m), round((R.y_max - R.y_min) / cell_m)
    seen = np.zeros((nx, ny), bool)
    for line in moving:
        pts = line.points_compensated
        pts = pts[R.contains(pts)]
        i = np.clip(((pts[:, 0] - R.x_min) / cell_m).astype(int), 0, nx - 1)
        j = np.clip(((pts[:, 1] - R.y_min) / cell_m).astype(int), 0, ny - 1)
        seen[i, j] = True
    return float(seen.mean())


def look_ahead_m(moving: list) -> float:
    """Mean over the moving lines of the median distance ahead of the rover of their valid points."""
    ahead = [float(np.median(line.local_compensated[:, 1])) for line in moving if len(line.local_compensated)]
    return float(np.mean(ahead)) if ahead else math.nan


def run_one(name: str, seed: int, speed_m_s: float, preset: str, variant: str, tables: dict) -> dict:
    """One run in direct mode: judged metrics, ROC events, tilt and coverage. ``variant``: "plan",
    "schedule" (``tables`` added to the onboard config) or "nodA-B" (the plan's nod between A and B deg)."""
    from scenarios.format.loader import parse_scenario, read_scenario
    from scenarios.format.onboard import travel_config
    from scenarios.judging.onboard_run import judge_onboard
    from scenarios.runners.direct import simulate_run

    data, source = read_scenario(name)
    data.setdefault("rover", {})["speed_m_s"] = speed_m_s
    data.setdefault("lrf", {})["preset"] = preset
    if variant.startswith("nod"):
        start, end = (float(x) for x in variant[3:].split("-"))
        data.setdefault("tilt", {}).update(plan="nod", start_deg=start, end_deg=end)
    scn = parse_scenario(data, source, seed=seed, mode="direct")
    t0 = time.perf_counter()
    direct = simulate_run(scn, onboard_tables=tables if variant == "schedule" else None)
    try:
        metrics = judge_onboard(scn, direct.output, direct.bench.world.truth).metrics
        rover = direct.bench.world.truth.channel("rover")
    finally:
        direct.bench.close()
    records = direct.output.records or []
    moving = direct.output.lines.get("moving", [])
    series, drive_s = roc.run_series(records, rover, travel_config(scn.estimator).slip_filter.v_min_mps)
    tilt = np.degrees([line.tilt_rad for line in moving])
    return {"history": name, "seed": seed, "speed_m_s": speed_m_s, "preset": preset, "variant": variant,
            "drive_s": drive_s, "wall_s": time.perf_counter() - t0,
            "metrics": {k: roc._num(metrics.get(k)) for k in KEEP},
            "coverage": coverage(moving), "look_ahead_m": look_ahead_m(moving),
            "tilt_deg": {"min": float(tilt.min()), "max": float(tilt.max()),
                         "below_35_share": float(np.mean(tilt < 35.0 - 0.5))} if tilt.size else {},
            "schedule": direct.onboard.get("tilt_schedule"), "series": series,
            "events": roc.events_of(series)}


def part_name(name: str, seed: int, speed_m_s: float, preset: str, variant: str) -> str:
    """The JSON part of one run."""
    return f"{variant}__{roc.part_name(name, seed, speed_m_s, preset)}"


def compared(rows: list[dict]) -> dict:
    """Per variant: the false alarms, delays, slip RMSE, coverage and the ROC pooled (bench_slip_roc)."""
    out: dict = {}
    for variant in dict.fromkeys(r["variant"] for r in rows):
        group = [r for r in rows if r["variant"] == variant]
        if not group:
            continue
        m = {k: np.array([np.nan if r["metrics"][k] is None else r["metrics"][k] for r in group], float)
             for k in KEEP}
        with np.errstate(invalid="ignore"):
            out[variant] = {
                "runs": len(group),
                "pairs_with": {k: int((m[k] > 0).sum()) for k in ("false_cautions", "false_warnings",
                                                                  "false_stuck")},
                **{f"{k}_median": _median(m[k]) for k in ("warning_delay_m", "stuck_delay_m",
                                                          "oracle_warning_delay_m", "oracle_stuck_delay_m",
                                                          "slip_rmse", "travel_rmse_mm",
                                                          "compensated_truth_error_mm")},
                **{f"{k}_max": _max(m[k]) for k in ("warning_delay_m", "stuck_delay_m")},
                "slip_rmse_mean": float(np.nanmean(m["slip_rmse"])),
                "coverage_mean": float(np.mean([r["coverage"] for r in group])),
                "look_ahead_m_mean": float(np.mean([r["look_ahead_m"] for r in group])),
                "narrow_line_share": float(np.mean([r["tilt_deg"].get("below_35_share", 0.0)
                                                    for r in group])),
                "lines_lost": float(np.nansum(m["lines_lost"])),
                "roc": roc.pooled(group)}
    return out


def _median(v: np.ndarray) -> float:
    v = v[~np.isnan(v)]
    return float(np.median(v)) if v.size else math.nan


def _max(v: np.ndarray) -> float:
    v = v[~np.isnan(v)]
    return float(np.max(v)) if v.size else math.nan


def table(summary: dict) -> str:
    """A Markdown table: one column per variant."""
    rows = [("runs", "runs", "{:d}"),
            ("pairs with a false caution", ("pairs_with", "false_cautions"), "{:d}"),
            ("pairs with a false warning", ("pairs_with", "false_warnings"), "{:d}"),
            ("pairs with a false stuck alarm", ("pairs_with", "false_stuck"), "{:d}"),
            ("warning_delay_m, median (mm)", "warning_delay_m_median", "mm"),
            ("warning_delay_m, worst (mm)", "warning_delay_m_max", "mm"),
            ("oracle_warning_delay_m, median (mm)", "oracle_warning_delay_m_median", "mm"),
            ("stuck_delay_m, median (mm)", "stuck_delay_m_median", "mm"),
            ("stuck_delay_m, worst (mm)", "stuck_delay_m_max", "mm"),
            ("oracle_stuck_delay_m, median (mm)", "oracle_stuck_delay_m_median", "mm"),
            ("slip_rmse, median (mean)", None, "rmse"),
            ("travel_rmse_mm, median", "travel_rmse_mm_median", "{:.2f}"),
            ("map vs truth, compensated_truth_error_mm, median", "compensated_truth_error_mm_median",
             "{:.2f}"),
            ("coverage of the paper's region (5 cm cells), mean", "coverage_mean", "{:.3f}"),
            ("look-ahead of the moving lines (m), mean", "look_ahead_m_mean", "{:.2f}"),
            ("share of the moving lines below 34.5 deg", "narrow_line_share", "{:.3f}"),
            ("lines lost", "lines_lost", "{:.0f}")]
    names = list(summary)
    out = ["| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, key, fmt in rows:
        cells = []
        for v in names:
            s = summary[v]
            if fmt == "rmse":
                cells.append(f"{s['slip_rmse_median']:.3f} ({s['slip_rmse_mean']:.3f})")
                continue
            val = s[key[0]][key[1]] if isinstance(key, tuple) else s[key]
            cells.append(f"{1e3 * val:.0f}" if fmt == "mm" else fmt.format(val))
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    out += ["", "| variant | group | level | events | no-change driving (h) | onboard false / h | onboard "
            "median (p95) mm | oracle at that rate: median (p95) mm | median ratio |", "|" + "---|" * 9]
    for v in names:
        for group, entry in summary[v]["roc"].items():
            for lv in roc.LEVELS:
                out.append(f"| {v} | {group} | {lv} | {roc.roc_cells(entry[lv])} |")
    return "\n".join(out)


def main() -> None:
    """Parse options, run the missing runs on Dask, print the comparison as JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--histories", nargs="+", default=None)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    ap.add_argument("--speed-cm-s", type=float, default=2.0)
    ap.add_argument("--preset", default="datasheet", choices=["datasheet", "ideal"])
    ap.add_argument("--near", nargs=2, type=float, default=[35.0, 20.0], metavar=("START_DEG", "END_DEG"))
    ap.add_argument("--narrow-at", default="caution", choices=["caution", "warning", "stuck"])
    ap.add_argument("--min-hold-s", type=float, default=5.0)
    ap.add_argument("--widen-after-s", type=float, default=2.0)
    ap.add_argument("--nods", nargs="+", default=None, metavar="A-B",
                    help="instead: the plan's nod between A and B deg (no schedule), one variant per range")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("out/bench_tilt_schedule"))
    ap.add_argument("--table", type=Path, default=None)
    a = ap.parse_args()
    tables = {"tilt_schedule": schedule_table(tuple(a.near), a.narrow_at, a.min_hold_s, a.widen_after_s)}
    names = a.histories or roc.histories()
    a.out.mkdir(parents=True, exist_ok=True)
    variants = [f"nod{r}" for r in a.nods] if a.nods else VARIANTS
    grid = [(n, s, a.speed_cm_s / 100, a.preset, v) for v in variants for s in a.seeds for n in names]
    todo = [g for g in grid if not (a.out / part_name(*g)).exists()]
    t0 = time.perf_counter()
    if todo:
        roc.run_on_dask(todo, a.out, a.workers, run_one, part_name, (tables,))
    rows = [json.loads((a.out / part_name(*g)).read_text()) for g in grid if (a.out / part_name(*g)).exists()]
    summary = compared(rows)
    if a.table:
        a.table.write_text(table(summary) + "\n")
    brief = {v: {k: x for k, x in s.items() if k != "roc"} for v, s in summary.items()}
    print(json.dumps({"benchmark": "tilt_schedule", "schedule": tables["tilt_schedule"],
                      "grid_runs": len(grid), "runs_pooled": len(rows), "ran": len(todo),
                      "wall_s": round(time.perf_counter() - t0, 1), "summary": brief}, indent=1))
    (a.out / "summary.json").write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
