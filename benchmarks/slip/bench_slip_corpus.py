"""Slip filter on recorded bench drives: record the corpus once (cached .npz), replay the filter. Prints JSON.

Each drive is a library scenario in direct mode on a terrain seed (the no-slip drives: ``slip_ramp``
without slip, ``--duration`` s long); it is simulated once and cached in ``--dir`` (outside the
repository), then the slip filter and alarms (the defaults, or ``--filter`` / ``--alarm`` KEY=VALUE
overrides) replay every drive in seconds (scenarios.slip_research.corpus). Per group (no slip or slip
histories, per speed): the drives, the false alarms, the highest settled slip without slip, and how
many drives meet each criterion.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from estimator.errors import ConfigError
from estimator.slip.alarms import AlarmConfig
from estimator.slip.filter import SlipFilterConfig
from estimator.slip.travel import TravelConfig
from scenarios.slip_research.corpus import drive_scenario, load, record_drive, replay, save, settled_max
from scenarios.slip_research.histories import HISTORIES, SLIP_CHECKS, slip_verdicts
from scenarios.slip_research.oracle import calibrated, oracle_metrics


def ensure(root: Path, job: tuple[str, int, float, bool], duration_s: float) -> dict:
    """The drive (history, seed, speed in cm/s, no slip) from the cache, simulated and saved when missing."""
    name, seed, v, no_slip = job
    path = root / f"{'noslip' if no_slip else name}_s{seed}_v{v:g}.npz"
    if not path.exists():
        scn = drive_scenario(name, seed, v / 100, duration_s if no_slip else None, no_slip)
        save(path, record_drive(scn), name="noslip" if no_slip else name, seed=seed, speed_cm_s=v)
    return load(path)


def overrides(pairs: list[str], cls: type, ap: argparse.ArgumentParser) -> object:
    """A config of ``cls`` with KEY=VALUE overrides (values read as JSON numbers or booleans)."""
    values = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        try:
            values[key] = json.loads(text)
        except json.JSONDecodeError:
            ap.error(f"{pair!r}: must be KEY=VALUE with a number or true/false as the value")
        if not sep:
            ap.error(f"{pair!r}: must be KEY=VALUE")
    try:
        return cls(**values)
    except TypeError as e:
        ap.error(f"{cls.__name__}: {e}; known keys: {', '.join(f.name for f in dataclasses.fields(cls))}")
    except ConfigError as e:
        ap.error(str(e))


def row(drive: dict, config: TravelConfig, oracle: bool = False) -> dict:
    """One drive replayed: its metrics and verdicts (and the oracles', scenarios.slip_research.oracle)."""
    res = replay(drive, config)
    m = res["metrics"]
    out = {**drive["meta"], **{k: m[k] for k in SLIP_CHECKS}, "max_slip_settled": settled_max(drive, res),
           "slip_sigma_coverage": round(m["slip_sigma_coverage"], 3),
           "passed": slip_verdicts(m)}
    if oracle and drive["meta"]["name"] != "noslip":
        for key, d in (("oracle", drive), ("oracle_calibrated", calibrated(drive))):
            om = oracle_metrics(d, config.alarm)
            out[key] = {**{k: om[k] for k in SLIP_CHECKS}, "passed": slip_verdicts(om)}
    return out


def by_history(rows: list[dict]) -> dict:
    """Per history and speed: drives, how many pass every criterion (filter and oracles), the median share
    of judged lines inside the filter's 2-sigma band."""
    out: dict = {}
    for r in rows:
        if r["name"] == "noslip":
            continue
        g = out.setdefault(f"{r['name']}_{r['speed_cm_s']:g}cm_s", {"drives": 0, "sigma_coverage": []})
        g["drives"] += 1
        g["sigma_coverage"].append(r["slip_sigma_coverage"])
        for key in ("filter", "oracle", "oracle_calibrated"):
            res = r if key == "filter" else r.get(key)
            if res is not None:
                g[key] = g.get(key, 0) + all(res["passed"].values())
    for g in out.values():
        g["sigma_coverage_2sigma_median"] = round(float(np.nanmedian(g.pop("sigma_coverage"))), 3)
    return out


def summary(rows: list[dict]) -> dict:
    """Per group (no slip or slip, per speed): drives, false alarms, top settled slip, passes, 2-sigma
    coverage (median and lowest over the drives)."""
    out: dict = {}
    for r in rows:
        key = f"{'no_slip' if r['name'] == 'noslip' else 'histories'}_{r['speed_cm_s']:g}cm_s"
        g = out.setdefault(key, {"drives": 0, "false_alarm_count": 0, "drives_with_false_alarm": 0,
                                 "max_slip_settled": 0.0, "passing": {k: 0 for k in (*SLIP_CHECKS, "all")}})
        g["drives"] += 1
        g["false_alarm_count"] += r["false_alarms"]
        g["drives_with_false_alarm"] += r["false_alarms"] > 0
        g["max_slip_settled"] = round(max(g["max_slip_settled"], r["max_slip_settled"]), 3)
        g.setdefault("sigma_coverage", []).append(r["slip_sigma_coverage"])
        g["passing"]["all"] += all(r["passed"].values())
        for k in SLIP_CHECKS:
            g["passing"][k] += r["passed"][k]
        for name in ("oracle", "oracle_calibrated"):
            if name in r:
                p = g.setdefault(f"{name}_passing", {k: 0 for k in (*SLIP_CHECKS, "all")})
                p["all"] += all(r[name]["passed"].values())
                for k in SLIP_CHECKS:
                    p[k] += r[name]["passed"][k]
    for g in out.values():
        cov = np.array(g.pop("sigma_coverage"), float)
        g["sigma_coverage_2sigma"] = {"median": round(float(np.nanmedian(cov)), 3),
                                      "min": round(float(np.nanmin(cov)), 3)}
    return out


def main() -> None:
    """Parse options, record the missing drives, replay the filter on all of them, print JSON."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--dir", type=Path, default=Path("/tmp/slip_corpus"))
    ap.add_argument("--histories", nargs="*", default=sorted(HISTORIES), choices=sorted(HISTORIES))
    ap.add_argument("--seeds", nargs="*", type=int, default=[200, 201])
    ap.add_argument("--no-slip-seeds", nargs="*", type=int, default=[300, 301, 302, 303, 304, 305])
    ap.add_argument("--duration", type=float, default=60.0, help="length of a no-slip drive (s)")
    ap.add_argument("--speeds-cm-s", nargs="+", type=float, default=[2.0])
    ap.add_argument("--filter", nargs="*", default=[], metavar="KEY=VALUE", help="SlipFilterConfig overrides")
    ap.add_argument("--alarm", nargs="*", default=[], metavar="KEY=VALUE", help="AlarmConfig overrides")
    ap.add_argument("--oracle", action="store_true",
                    help="also judge the oracles that know each history's shape (slip_oracle): the ceiling")
    a = ap.parse_args()
    config = TravelConfig(slip_filter=overrides(a.filter, SlipFilterConfig, ap),
                          alarm=overrides(a.alarm, AlarmConfig, ap))
    if a.duration <= 5 or any(not 0 < v <= 5 for v in a.speeds_cm_s):
        ap.error("--duration must exceed 5 s and every speed lie in (0, 5] cm/s")
    t0 = time.perf_counter()
    jobs = [(j, v) for v in a.speeds_cm_s for j in [("slip_ramp", s, v, True) for s in a.no_slip_seeds]
            + [(h, s, v, False) for h in a.histories for s in a.seeds]]
    rows = [row(ensure(a.dir, job, a.duration), config, a.oracle) for job, _ in jobs]
    print(json.dumps({"benchmark": "slip_corpus", "config": {**vars(a), "dir": str(a.dir)},
                      "summary": summary(rows), "by_history": by_history(rows), "runs": rows,
                      "wall_s": round(time.perf_counter() - t0, 1)}, indent=1))


if __name__ == "__main__":
    main()
