"""The slip alarms' ROC on Dask: false alarms per hour of driving against the delay in commanded travel.

Every (history, terrain seed, speed, LRF preset) of the grid runs in direct mode on a Dask LocalCluster
(one process per worker, one thread each). Each run's per-line travel records and truth give, per rise of
the truth through the warning and the stuck threshold (scenarios.judging.slip_oracle.roc_events): the
no-change part before it (its driving time), the onboard's false alarms there and its delay, and the CUSUM
oracle's false alarms and delay at each threshold of a ladder (a shortfall in mm), and at the onboard's own
rate.

Pooled per (speed, preset, level): the onboard's point (false alarms per hour of the no-change parts'
driving, median and 95th percentile of the delay) and the oracle's curve (the same at each threshold).
Each finished run is a JSON part in ``--out`` (resumed: only the runs without a part run) with its series
(per-line travel, truth, alarms), so ``--rejudge`` recomputes the events without simulating again. A part
also keeps what the slip filter was fed per line (``series["corpus"]``), so ``--replay`` runs the slip
filter and alarms again on it (``--filter`` / ``--alarm`` KEY=VALUE overrides, in a fraction of a second
per run; the matcher's prior never depends on the filter, and the replay reproduces the run's slip, which
``replay_slip_diff`` reports). Prints the summary as JSON with issue 23's first must-hold per group
(``must_hold``: per pair, false warnings and stuck alarms, the share of false cautions, warning_delay_m
against the oracle's in median and 95th percentile, stuck alarms later than 2 x the oracle's, ``--pairs``
each pair's metrics); ``--figure`` writes the curves to a PNG, ``--table`` a Markdown table.

    .venv/bin/python benchmarks/slip/bench_slip_roc.py --seeds 0 1 2 3 --speeds-cm-s 2 --presets datasheet
    .venv/bin/python benchmarks/slip/bench_slip_roc.py --seeds $(seq 0 23) --speeds-cm-s 1 2 5 \
        --presets datasheet ideal --workers 2        # the whole grid: 7 x 24 x 3 x 2 = 1008 runs
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

THRESHOLDS = np.r_[0.0, np.geomspace(0.5e-3, 0.3, 40)]
"""The oracle's CUSUM thresholds as shortfalls (m): how far the measured travel must fall behind the
mid-point slip's (scenarios.judging.slip_oracle.roc_events)."""
LEVELS = ("warning", "stuck")
KEEP = ("slip_rmse", "false_cautions", "false_warnings", "false_stuck", "warning_delay_m", "stuck_delay_m",
        "oracle_warning_delay_m", "oracle_stuck_delay_m", "oracle_line_noise_mm", "travel_rmse_mm",
        "warning_delay_s", "stuck_delay_s", "lines_lost", "warning_rises", "stuck_rises",
        "alarm_clear_delay_s")
"""The judged metrics each part keeps."""
FALSE = {"warning": "false_warnings", "stuck": "false_stuck"}
"""Each level's false-alarm metric."""


def histories() -> list[str]:
    """The library's slip histories (every file that extends slip_base)."""
    from scenarios.registry import extending

    return sorted(extending("slip_base"))


def run_one(name: str, seed: int, speed_m_s: float, preset: str) -> dict:
    """One run in direct mode: its judged metrics and the ROC events of each level."""
    from scenarios.format.loader import parse_scenario, read_scenario
    from scenarios.format.onboard import travel_config
    from scenarios.judging.onboard_run import judge_onboard
    from scenarios.runners.direct import simulate_run

    data, source = read_scenario(name)
    data.setdefault("rover", {})["speed_m_s"] = speed_m_s
    data.setdefault("lrf", {})["preset"] = preset
    scn = parse_scenario(data, source, seed=seed, mode="direct")
    t0 = time.perf_counter()
    direct = simulate_run(scn)
    try:
        metrics = judge_onboard(scn, direct.output, direct.bench.world.truth).metrics
        rover = direct.bench.world.truth.channel("rover")
    finally:
        direct.bench.close()
    records = direct.output.records or []
    cfg = travel_config(scn.estimator)
    series, drive_s = run_series(records, rover, cfg.slip_filter.v_min_mps)
    series["corpus"] = corpus_of(records, direct.bench.timeline.move_start_s)
    return {"history": name, "seed": seed, "speed_m_s": speed_m_s, "preset": preset,
            "drive_s": drive_s, "wall_s": time.perf_counter() - t0,
            "metrics": {k: _num(metrics.get(k)) for k in KEEP}, "series": series,
            "events": events_of(series, cfg.alarm)}


def run_series(records: list, rover: dict, v_min_mps: float) -> tuple[dict, float]:
    """A run's series for the judge (per-line travel, truth, alarms) and its driving time (s)."""
    from scenarios.judging.slip_events import truth_from_log
    from scenarios.judging.slip_oracle import Lines

    truth = truth_from_log(rover, v_min_mps)
    lines = Lines.of([r.t_s for r in records], [r.travel.d_m for r in records], [r.d_cmd_m for r in records],
                     [r.travel.valid for r in records])
    series = {"lines": {"t_s": lines.t_s.tolist(), "x_m": lines.x_m.tolist(), "c_m": lines.c_m.tolist()},
              "truth": {"t_s": truth.t_s.tolist(), "slip": truth.slip.tolist(),
                        "driving": truth.driving.astype(bool).tolist(),
                        "commanded_m": np.asarray(truth.commanded_m).tolist()},
              "alarms": [[a.t_s, int(a.level), a.value, a.threshold, a.sigma]
                         for r in records for a in r.alarms]}
    dt = np.diff(truth.t_s)
    return series, float(dt[truth.driving[:-1].astype(bool)].sum())


def corpus_of(records: list, move_start_s: float) -> dict:
    """What the slip filter and alarms were fed per line (replayed by ``--replay`` without simulating)."""
    return {"t_s": [r.t_s for r in records], "y_m": [r.travel.y_m for r in records],
            "d_m": [r.travel.d_m for r in records], "sigma_m": [r.travel.sigma_m for r in records],
            "valid": [bool(r.travel.valid) for r in records],
            "line_d_cmd_m": [r.line_d_cmd_m for r in records],
            "d_cmd_m": [r.d_cmd_m for r in records], "v_cmd_mps": [r.v_cmd_mps for r in records],
            "slip": [r.slip.slip for r in records], "sigma": [r.slip.sigma for r in records],
            "filter_sigma": [r.slip.filter_sigma for r in records], "move_start_s": move_start_s}


def events_of(series: dict, alarm_cfg=None) -> dict:
    """The ROC events of each level from a run's stored series (lines, truth, alarms)."""
    from estimator.slip.alarms import Alarm, AlarmConfig, Level
    from scenarios.judging.slip_events import Truth
    from scenarios.judging.slip_oracle import Lines, roc_events

    ln, tr = series["lines"], series["truth"]
    lines = Lines(np.asarray(ln["t_s"], float), np.asarray(ln["x_m"], float), np.asarray(ln["c_m"], float))
    truth = Truth(np.asarray(tr["t_s"], float), np.asarray(tr["slip"], float),
                  np.asarray(tr["driving"], bool), commanded_m=np.asarray(tr["commanded_m"], float))
    alarms = [Alarm(t, Level(lv), v, th, sg) for t, lv, v, th, sg in series["alarms"]]
    cfg = alarm_cfg or AlarmConfig()
    return {lv: roc_events(lines, truth, alarms, Level[lv.upper()], cfg, THRESHOLDS) for lv in LEVELS}


def replayed(row: dict, config) -> dict:
    """A part with its slip filter and alarms replayed on its stored lines (``series["corpus"]``) under
    ``config`` (a TravelConfig): its event and oracle metrics, its alarms and ROC events recomputed."""
    from estimator.slip.alarms import Alarm
    from estimator.slip.travel import SlipWatch
    from estimator.slip.travel_estimate import TravelEstimate
    from scenarios.judging.slip_events import Truth, event_metrics, settle_start
    from scenarios.judging.slip_oracle import Lines, oracle_metrics

    cp, tr = row["series"]["corpus"], row["series"]["truth"]
    watch, est, sig, alarms = SlipWatch(config), [], [], []
    for i, t in enumerate(cp["t_s"]):
        te = (TravelEstimate(t, cp["y_m"][i], cp["d_m"][i], cp["sigma_m"][i], True) if cp["valid"][i]
              else TravelEstimate.invalid(t, "no estimate (recorded)"))
        slip, changes = watch.update(te, cp["line_d_cmd_m"][i], cp["v_cmd_mps"][i])
        est.append(slip.slip)
        sig.append(slip.sigma)
        alarms += changes
    truth = Truth(np.asarray(tr["t_s"], float), np.asarray(tr["slip"], float),
                  np.asarray(tr["driving"], bool), commanded_m=np.asarray(tr["commanded_m"], float))
    t = np.asarray(cp["t_s"], float)
    start = settle_start(truth, float(cp["move_start_s"]), SETTLE_S)
    m = event_metrics(t, np.array(est, float), alarms, truth, config.alarm, start, np.array(sig, float))
    lines = Lines.of(t, cp["d_m"], cp["d_cmd_m"], cp["valid"])
    m.update(oracle_metrics(lines, truth, alarms, config.alarm))
    series = {**row["series"], "alarms": [[a.t_s, int(a.level), a.value, a.threshold, a.sigma]
                                          for a in alarms if isinstance(a, Alarm)]}
    metrics = {k: _num(m[k] if k in m else row["metrics"].get(k)) for k in KEEP}
    same = np.abs(np.array(est, float) - np.asarray(cp["slip"], float))
    return {**row, "metrics": metrics, "series": series, "events": events_of(series, config.alarm),
            "replay_slip_diff": float(np.nanmax(same)) if np.isfinite(same).any() else 0.0}


SETTLE_S = 3.0
"""As the bench judge (scenarios.judging.slip_metrics): slip RMSE after this long into the moving part."""


def must_hold(rows: list[dict]) -> dict:
    """Issue 23's first must-hold per (speed, preset), per pair: the pairs with a false warning or stuck
    alarm, the share with a false caution, the median and 95th percentile of warning_delay_m against the
    oracle's (the pairs with a warning rise), and the pairs whose stuck alarm is later than 2 x the oracle's
    or any alarm more than 10 mm early."""
    out: dict = {}
    for key in sorted({(r["speed_m_s"], r["preset"]) for r in rows}):
        g = [r["metrics"] for r in rows if (r["speed_m_s"], r["preset"]) == key]
        w = np.array([(m["warning_delay_m"], m["oracle_warning_delay_m"]) for m in g if m["warning_rises"]],
                     float).reshape(-1, 2)
        out[f"{key[0] * 100:g} cm/s, {key[1]}"] = {
            "pairs": len(g),
            "false_warning_pairs": sum(m["false_warnings"] > 0 for m in g),
            "false_stuck_pairs": sum(m["false_stuck"] > 0 for m in g),
            "false_caution_share": sum(m["false_cautions"] > 0 for m in g) / len(g),
            "warning_pairs": len(w),
            "warning_median_m": _stat(w[:, 0], 50), "oracle_warning_median_m": _stat(w[:, 1], 50),
            "warning_p95_m": _stat(w[:, 0], 95), "oracle_warning_p95_m": _stat(w[:, 1], 95),
            "warning_over_1_3x_pairs": int((w[:, 0] > 1.3 * w[:, 1]).sum()),
            "stuck_over_2x_pairs": sum(m["stuck_delay_m"] > 2 * m["oracle_stuck_delay_m"] for m in g),
            "early_pairs": sum(min(m["warning_delay_m"], m["stuck_delay_m"]) < -0.01 for m in g),
            "slip_rmse_pairs": sum(m["slip_rmse"] <= 0.05 for m in g)}
    return out


def _stat(v: np.ndarray, q: float) -> float:
    return float(np.percentile(v, q, method="higher")) if v.size else math.nan


def _num(v) -> float | None:
    return None if v is None else float(v)


def part_name(name: str, seed: int, speed_m_s: float, preset: str) -> str:
    """The JSON part of one run."""
    return f"{name}__s{seed}__v{speed_m_s * 100:g}__{preset}.json"


def pooled(rows: list[dict]) -> dict:
    """Per (speed, preset, level): the onboard's point and the oracle's curve (see the module docstring)."""
    out: dict = {}
    for key in sorted({(r["speed_m_s"], r["preset"]) for r in rows}):
        group = [r for r in rows if (r["speed_m_s"], r["preset"]) == key]
        drive_h = sum(r["drive_s"] for r in group) / 3600
        entry: dict = {"runs": len(group), "drive_h": drive_h,
                       "false_per_pair": {k: sum(bool(r["metrics"][k]) for r in group) / len(group)
                                          for k in ("false_cautions", "false_warnings", "false_stuck")}}
        for lv in LEVELS:
            ev = [e for r in group for e in r["events"][lv]]
            quiet_h = sum(e["quiet_drive_s"] for e in ev) / 3600
            onboard = np.array([e["onboard_delay_m"] for e in ev], float)
            matched = np.array([e["oracle_delay_m"] for e in ev], float)
            n = len(THRESHOLDS)
            fa = np.array([e["oracle_false"] for e in ev], float).reshape(len(ev), n)
            delays = np.array([e["oracle_delays_m"] for e in ev], float).reshape(len(ev), n)
            entry[lv] = {
                "events": len(ev), "quiet_drive_h": quiet_h,
                "whole_drive_false_per_h": _rate(sum(r["metrics"][FALSE[lv]] for r in group), drive_h),
                "onboard": {"false_per_h": _rate(sum(e["onboard_false"] for e in ev), quiet_h),
                            **_spread(onboard)},
                "oracle_at_onboard_rate": _spread(matched),
                "ratio_median": _ratio(onboard, matched),
                "oracle": [{"shortfall_m": float(h), "false_per_h": _rate(float(fa[:, j].sum()), quiet_h),
                            **_spread(delays[:, j])} for j, h in enumerate(THRESHOLDS)] if ev else []}
        out[f"{key[0] * 100:g} cm/s, {key[1]}"] = entry
    return out


def _rate(n: float, hours: float) -> float:
    return n / hours if hours > 0 else math.nan


def _spread(v: np.ndarray) -> dict:
    if not v.size:
        return {"median_m": math.nan, "p95_m": math.nan, "never": 0}
    with np.errstate(invalid="ignore"):  # inf (never) sorts last; its neighbour's difference is NaN
        return {"median_m": float(np.median(v)), "p95_m": float(np.percentile(v, 95, method="higher")),
                "never": int(np.isinf(v).sum())}


def _ratio(onboard: np.ndarray, oracle: np.ndarray) -> float:
    """Median over the events of onboard / oracle delay (events whose oracle delay is positive; an event
    that neither detector alarms on has no ratio, one that only the oracle misses counts as 0)."""
    ok = (oracle > 0) & ~(np.isinf(onboard) & np.isinf(oracle))
    return float(np.median(onboard[ok] / oracle[ok])) if ok.any() else math.nan


def figure(summary: dict, path: Path) -> None:
    """The curves: false alarms per hour (log) against the median delay (mm), per group and level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(LEVELS), figsize=(10, 4), squeeze=False)
    for ax, lv in zip(axes[0], LEVELS, strict=True):
        for name, entry in summary.items():
            curve = [p for p in entry[lv]["oracle"] if math.isfinite(p["median_m"])]
            line, = ax.plot([1e3 * p["median_m"] for p in curve],
                            [max(p["false_per_h"], 0.5) for p in curve], label=f"oracle, {name}")
            on = entry[lv]["onboard"]
            ax.plot([1e3 * on["median_m"]], [max(on["false_per_h"], 0.5)], "o", color=line.get_color(),
                    label=f"onboard, {name}")
        ax.set_yscale("log")
        ax.set_xlabel(f"median {lv} delay, mm of commanded travel")
        ax.set_ylabel("false alarms / h of no-change driving (0 at 0.5)")
        ax.set_title(lv)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def table(summary: dict) -> str:
    """A Markdown table: the onboard's point and the oracle at its rate, per group and level."""
    head = ("| group | level | events | no-change driving (h) | onboard false / h | onboard median (p95) mm "
            "| oracle at that rate: median (p95) mm | median ratio | never (onboard / oracle) |")
    rows = [head, "|" + "---|" * 9]
    for name, entry in summary.items():
        for lv in LEVELS:
            e = entry[lv]
            never = f"{e['onboard']['never']} / {e['oracle_at_onboard_rate']['never']}"
            rows.append(f"| {name} | {lv} | {roc_cells(e)} | {never} |")
    return "\n".join(rows)


def roc_cells(e: dict) -> str:
    """One ROC entry's table cells: events, driving, the onboard's rate and delays, the oracle's, ratio."""
    on, orc = e["onboard"], e["oracle_at_onboard_rate"]
    return (f"{e['events']} | {e['quiet_drive_h']:.3f} | {on['false_per_h']:.1f} | "
            f"{1e3 * on['median_m']:.1f} ({1e3 * on['p95_m']:.1f}) | "
            f"{1e3 * orc['median_m']:.1f} ({1e3 * orc['p95_m']:.1f}) | {e['ratio_median']:.2f}")


def main() -> None:
    """Parse options, run the missing runs on Dask, print the pooled summary as JSON."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--histories", nargs="+", default=None)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3])
    ap.add_argument("--speeds-cm-s", nargs="+", type=float, default=[2.0])
    ap.add_argument("--presets", nargs="+", default=["datasheet"], choices=["datasheet", "ideal"])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("out/bench_slip_roc"))
    ap.add_argument("--figure", type=Path, default=None)
    ap.add_argument("--table", type=Path, default=None)
    ap.add_argument("--no-run", action="store_true", help="only pool the parts already in --out")
    ap.add_argument("--rejudge", action="store_true",
                    help="recompute each part's events from its stored series (the oracle changed), no run")
    ap.add_argument("--replay", action="store_true",
                    help="replay the slip filter and alarms (--filter, --alarm) on each part's stored lines "
                         "(parts that hold them), no run")
    ap.add_argument("--filter", nargs="*", default=[], metavar="KEY=VALUE", help="SlipFilterConfig overrides")
    ap.add_argument("--alarm", nargs="*", default=[], metavar="KEY=VALUE", help="AlarmConfig overrides")
    ap.add_argument("--pairs", action="store_true", help="also print each pair's judged metrics")
    a = ap.parse_args()
    names = a.histories or histories()
    a.out.mkdir(parents=True, exist_ok=True)
    grid = [(n, s, v / 100, p) for p in a.presets for v in a.speeds_cm_s for s in a.seeds for n in names]
    todo = [g for g in grid if not (a.out / part_name(*g)).exists()]
    t0 = time.perf_counter()
    offline = a.no_run or a.rejudge or a.replay
    if todo and not offline:
        run_on_dask(todo, a.out, a.workers)
    rows = [json.loads((a.out / part_name(*g)).read_text()) for g in grid if (a.out / part_name(*g)).exists()]
    if a.rejudge:
        for r in rows:
            r["events"] = events_of(r["series"])
    if a.replay:
        config = travel_overrides(ap, a.filter, a.alarm)
        rows = [replayed(r, config) for r in rows]
    summary = pooled(rows)
    if a.figure:
        figure(summary, a.figure)
    if a.table:
        a.table.write_text(table(summary) + "\n")
    brief = {k: {lv: {x: v[lv][x] for x in ("events", "quiet_drive_h", "whole_drive_false_per_h", "onboard",
                                             "oracle_at_onboard_rate", "ratio_median")} for lv in LEVELS}
             | {"runs": v["runs"], "drive_h": v["drive_h"], "false_per_pair": v["false_per_pair"]}
             for k, v in summary.items()}
    print(json.dumps({"benchmark": "slip_roc", "grid_runs": len(grid), "runs_pooled": len(rows),
                      "ran": 0 if offline else len(todo),
                      "wall_s": round(time.perf_counter() - t0, 1),
                      "replay_slip_diff": max((r.get("replay_slip_diff", 0.0) for r in rows), default=0.0),
                      "must_hold": must_hold(rows), "summary": brief}
                     | ({"pairs": [{k: r[k] for k in ("history", "seed", "speed_m_s", "preset")}
                                   | r["metrics"] for r in rows]} if a.pairs else {}), indent=1))
    (a.out / "summary.json").write_text(json.dumps(summary, indent=1))


def travel_overrides(ap: argparse.ArgumentParser, filt: list[str], alarm: list[str]):
    """The default TravelConfig with SlipFilterConfig and AlarmConfig KEY=VALUE overrides (JSON values)."""
    from bench_slip_corpus import overrides  # beside this file: the corpus replay's same options

    from estimator.slip.alarms import AlarmConfig
    from estimator.slip.filter import SlipFilterConfig
    from estimator.slip.travel import TravelConfig

    return TravelConfig(slip_filter=overrides(filt, SlipFilterConfig, ap),
                        alarm=overrides(alarm, AlarmConfig, ap))


def run_on_dask(todo: list[tuple], out: Path, workers: int, run=None, name=None, extra: tuple = ()) -> None:
    """Each run ``run(*grid_point, *extra)`` as a Dask task; its part written to ``out / name(*grid_point)``
    as soon as it arrives (an error is printed, not kept). ``run`` and ``name`` default to this file's."""
    import os

    from dask.distributed import Client, LocalCluster, as_completed

    run, name = run or run_one, name or part_name
    here = str(Path(__file__).resolve().parent)  # the workers import the benchmarks from beside this file
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH", "")) if p)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        futures = {client.submit(run, *g, *extra, pure=False): g for g in todo}
        for fut in as_completed(futures):
            g = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # one failed run does not stop the others
                print(f"error {name(*g)}: {type(exc).__name__}: {exc}", flush=True)
                continue
            tmp = out / (name(*g) + ".tmp")
            tmp.write_text(json.dumps(row))
            tmp.rename(out / name(*g))
            print(f"done {name(*g)} ({row['wall_s']:.0f} s)", flush=True)

if __name__ == "__main__":
    main()
