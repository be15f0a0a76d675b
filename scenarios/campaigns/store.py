"""Where a campaign keeps its rows: one Parquet part per finished run, written atomically, named by its key.

A part is written to a temporary file in the same folder and renamed into place, so a part exists
whole or not at all; since its name is the run's key, a run finished twice (a worker lost after its
result was sent) still leaves one row. ``results.parquet`` is assembled from the parts of the
campaign's own runs, in the campaign's order.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from estimator.onboard.atomic import write_atomic

PARTS = "parts"
RESULTS = "results.parquet"
PLAN = "plan.json"


class RunStore:
    """The parts folder of a campaign's output directory."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = Path(out_dir)
        self.parts = self.out_dir / PARTS
        self.parts.mkdir(parents=True, exist_ok=True)

    def path(self, key: str) -> Path:
        """The part file of a run."""
        return self.parts / f"{key}.parquet"

    def done(self) -> set[str]:
        """Keys of the runs that have a part."""
        return {p.name[: -len(".parquet")] for p in self.parts.glob("*.parquet")}

    def errors(self) -> set[str]:
        """Keys of the stored runs whose row is an error row."""
        out = set()
        for key in self.done():
            status = pd.read_parquet(self.path(key), columns=["status"])["status"]
            if (status == "error").any():
                out.add(key)
        return out

    def write(self, row: Mapping[str, Any]) -> Path:
        """Store one finished run's row (atomically: temporary file, then rename)."""
        row = {**row, "finished_utc": datetime.now(UTC).isoformat(timespec="seconds")}
        return write_table(pd.DataFrame([row]), self.path(str(row["key"])))

    def table(self, runs: Iterable[Any]) -> pd.DataFrame:
        """The rows of the given runs that are stored, in the runs' order, with their labels."""
        frames, head = [], []
        for run in runs:
            if self.path(run.key).exists():
                labels = {"run": run.index, "seed": run.seed, **run.labels}
                part = pd.read_parquet(self.path(run.key)).drop(columns=list(labels), errors="ignore")
                frames.append(pd.DataFrame([labels]).join(part.reset_index(drop=True)))
                head = head or list(labels)
        if not frames:
            return pd.DataFrame()
        table = pd.concat(frames, ignore_index=True, sort=False)
        return table[ordered_columns(table.columns, head)]

    def write_plan(self, plan: Mapping[str, Any]) -> Path:
        """Write the campaign's plan (its runs and their keys) beside the parts."""
        path = self.out_dir / PLAN
        path.write_text(json.dumps(plan, indent=1, default=str) + "\n", encoding="utf-8")
        return path


FIRST = ("key", "status", "passed")
LAST = ("error", "traceback", "wall_s", "real_time_factor", "worker", "finished_utc")


def ordered_columns(columns: Iterable[str], head: list[str]) -> list[str]:
    """A fixed order: run, seed and the labels; key, status, passed; metrics; criteria (ok.*); the rest."""
    cols = set(columns)
    lead = [c for c in (*head, *FIRST) if c in cols]
    tail = [c for c in LAST if c in cols]
    middle = sorted(cols - set(lead) - set(tail))
    checks = [c for c in middle if c.startswith("ok.")]
    return lead + [c for c in middle if c not in checks] + checks + tail


def write_table(table: pd.DataFrame, path: Path) -> Path:
    """Save a table as Parquet atomically (under the user's umask, as the CSV beside it)."""
    return write_atomic(path, lambda f: table.to_parquet(f, index=False))
