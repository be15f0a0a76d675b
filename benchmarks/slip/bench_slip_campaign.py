"""No-slip false-alarm campaign (direct mode): alarms, worst slip and travel error per seed. Prints JSON."""

from __future__ import annotations

import argparse
import json
import time

from scenarios.reproduce.common import one_core
from scenarios.slip_research.sweeps import no_slip_campaign


def main() -> None:
    """Parse options, pin to one core, run the campaign and print the JSON result."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--seed0", type=int, default=100)
    a = ap.parse_args()
    t0 = time.perf_counter()
    with one_core():
        res = no_slip_campaign(a.runs, a.duration, a.seed0)
    res["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps({"benchmark": "slip_campaign", "config": vars(a), "results": res}, indent=1))


if __name__ == "__main__":
    main()
