"""slip_ramp over several terrain seeds (direct mode): slip RMSE, alarm delays and criteria per seed. JSON."""

from __future__ import annotations

import argparse
import json
import time

from scenarios.reproduce.common import one_core
from scenarios.slip_research.sweeps import slip_ramp_sweep


def main() -> None:
    """Parse options, pin to one core, run the sweep and print the JSON result."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seed0", type=int, default=3, help="first seed (the scenario's own is 3)")
    ap.add_argument("--seeds", type=int, default=8, help="number of consecutive seeds")
    a = ap.parse_args()
    if a.seeds < 1:
        ap.error(f"--seeds {a.seeds}: must be at least 1")
    t0 = time.perf_counter()
    with one_core():
        res = slip_ramp_sweep(list(range(a.seed0, a.seed0 + a.seeds)))
    res["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps({"benchmark": "slip_ramp_seeds", "config": vars(a), "results": res}, indent=1))


if __name__ == "__main__":
    main()
