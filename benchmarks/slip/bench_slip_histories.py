"""The slip histories of the library x terrain seeds x speeds, direct mode: pass count per criterion. JSON.

Every finished run is appended to ``--cache`` (JSON lines), so an interrupted sweep resumes without
repeating runs. The Dask ``rover-bench campaign`` runner does the same at scale; this loop is the
measurement behind the table in docs/results/slip.md.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from scenarios.slip_research.histories import HISTORIES, history_run, pass_table


def main() -> None:
    """Parse options, run the missing (history, seed, speed) runs, print the table as JSON."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--histories", nargs="+", default=sorted(HISTORIES), choices=sorted(HISTORIES))
    ap.add_argument("--seed0", type=int, default=3)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--speeds-cm-s", nargs="+", type=float, default=[2.0])
    ap.add_argument("--cache", type=Path, default=Path("out/bench_slip_histories.jsonl"))
    a = ap.parse_args()
    if a.seeds < 1 or any(not 0 < v <= 5 for v in a.speeds_cm_s):
        ap.error("--seeds must be >= 1 and every speed in (0, 5] cm/s")
    a.cache.parent.mkdir(parents=True, exist_ok=True)
    rows = [json.loads(line) for line in a.cache.read_text().splitlines()] if a.cache.exists() else []
    done = {(r["history"], r["seed"], r["speed_m_s"]) for r in rows}
    t0 = time.perf_counter()
    for v in a.speeds_cm_s:
        for seed in range(a.seed0, a.seed0 + a.seeds):
            for name in a.histories:
                if (name, seed, v / 100) in done:
                    continue
                row = history_run(name, seed, v / 100)
                rows.append(row)
                with a.cache.open("a") as f:
                    f.write(json.dumps(row) + "\n")
    want = [r for r in rows if r["history"] in a.histories and a.seed0 <= r["seed"] < a.seed0 + a.seeds
            and round(r["speed_m_s"] * 100, 6) in a.speeds_cm_s]
    print(json.dumps({"benchmark": "slip_histories", "config": {**vars(a), "cache": str(a.cache)},
                      "wall_s": round(time.perf_counter() - t0, 1), "table": pass_table(want),
                      "runs": want}, indent=1))


if __name__ == "__main__":
    main()
