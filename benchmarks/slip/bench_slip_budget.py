"""The slip filter against the error budget: library histories on synthetic travel with white per-line errors.

For each per-line sigma and speed, the share of (history, seed) pairs meeting every slip criterion (slip
RMSE, warning and stuck delays, clearing, no false alarm), without the bench: what the filter can do
when the matcher delivers that sigma. With ``--oracle``, beside it the same count for the oracle that
knows each history's shape (scenarios.slip_research.oracle) on the same errors: the ceiling. Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import time

from scenarios.slip_research.histories import HISTORIES, STOPS, slip_verdicts, synthetic_drive, synthetic_run
from scenarios.slip_research.oracle import oracle_metrics


def main() -> None:
    """Parse options, run the grid, print the pass counts as JSON."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sigmas-mm", nargs="+", type=float, default=[1.0, 1.5, 3.0, 8.8])
    ap.add_argument("--speeds-cm-s", nargs="+", type=float, default=[1.0, 2.0, 5.0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--oracle", action="store_true", help="also count the oracle's pairs (the ceiling)")
    a = ap.parse_args()
    if a.seeds < 1:
        ap.error(f"--seeds {a.seeds}: must be at least 1")
    t0, table = time.perf_counter(), []
    for sigma in a.sigmas_mm:
        for v in a.speeds_cm_s:
            rows = [slip_verdicts(synthetic_run(pts, sigma / 1e3, seed, v / 100, stops=STOPS.get(name, ())))
                    for name, pts in HISTORIES.items() for seed in range(a.seeds)]
            table.append({"sigma_mm": sigma, "speed_cm_s": v, "pairs": len(rows),
                          "all": sum(all(r.values()) for r in rows),
                          **{k: sum(r[k] for r in rows) for k in rows[0]}})
            if a.oracle:  # the same drives: synthetic_run replays synthetic_drive
                orc = [slip_verdicts(oracle_metrics(synthetic_drive(pts, sigma / 1e3, seed, v / 100,
                                                              stops=STOPS.get(name, ()))))
                       for name, pts in HISTORIES.items() for seed in range(a.seeds)]
                table[-1]["oracle_all"] = sum(all(r.values()) for r in orc)
                table[-1]["oracle"] = {k: sum(r[k] for r in orc) for k in orc[0]}
    print(json.dumps({"benchmark": "slip_budget", "config": vars(a), "table": table,
                      "wall_s": round(time.perf_counter() - t0, 1)}, indent=1))


if __name__ == "__main__":
    main()
