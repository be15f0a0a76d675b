"""Campaign throughput: runs per minute of ``rover-bench campaign`` on a LocalCluster of 1 and 2 workers.

The campaign is slip_ramp in direct mode driving ``--duration-s`` (default 5 s) after its standing
sweep, over ``--runs`` terrain seeds; each worker count runs it into a fresh folder. Runs per minute
count from the moment the cluster is up (its start-up is reported apart), to the last stored row.
Also checks that both tables are the same (timing columns aside). JSON.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from scenarios.campaigns.execute import TIMING_COLUMNS
from scenarios.campaigns.runner import run_campaign
from scenarios.campaigns.spec import load_campaign

CAMPAIGN = """
[campaign]
name = "bench"
scenario = "slip_ramp"
seeds = {{first = 100, count = {runs}}}

[set]
"scenario.duration_s" = {duration_s}
"""


def measure(path: Path, workers: int, out: Path) -> tuple[dict, object]:
    """One campaign on a fresh LocalCluster: its times and its table."""
    marks: dict[str, float] = {"start": time.perf_counter()}
    outcome = run_campaign(load_campaign(path), out, workers=workers,
                           on_client=lambda client: marks.setdefault("ready", time.perf_counter()))
    end = time.perf_counter()
    table = outcome.table
    running_s = end - marks["ready"]
    return {"workers": workers, "runs": len(table),
            "cluster_start_s": round(marks["ready"] - marks["start"], 2),
            "running_s": round(running_s, 2), "runs_per_minute": round(60.0 * len(table) / running_s, 2),
            "mean_run_wall_s": round(float(table["wall_s"].mean()), 2),
            "errors": int((table["status"] == "error").sum())}, table


def main() -> None:
    """Run the campaign on 1 and 2 workers and print the JSON."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=8, help="runs (terrain seeds) of the campaign")
    ap.add_argument("--duration-s", type=float, default=5.0, help="the moving part of each run")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    a = ap.parse_args()
    if a.runs < 1 or a.duration_s <= 0 or min(a.workers) < 1:
        ap.error("--runs, --duration-s and --workers must be positive")
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(CAMPAIGN.format(runs=a.runs, duration_s=a.duration_s), encoding="utf-8")
        results, tables = [], []
        for n in a.workers:
            res, table = measure(path, n, Path(tmp) / f"w{n}")
            results.append(res)
            tables.append(table.drop(columns=[c for c in TIMING_COLUMNS if c in table]))
    print(json.dumps({"benchmark": "campaign", "config": vars(a), "results": results,
                      "same_table_on_every_worker_count": all(t.equals(tables[0]) for t in tables[1:]),
                      "differences": [differences(tables[0], t) for t in tables[1:]]}, indent=1, default=str))


def differences(a, b) -> dict:
    """Where two tables differ: columns only in one, and per shared column the runs whose values differ."""
    out: dict = {"only_in_first": sorted(set(a) - set(b)), "only_in_second": sorted(set(b) - set(a))}
    for c in sorted(set(a) & set(b)):
        same = (a[c] == b[c]) | (a[c].isna() & b[c].isna())
        if not same.all():
            out[c] = {int(a["run"][i]): [a[c][i], b[c][i]] for i in same.index[~same]}
    return out


if __name__ == "__main__":
    main()
