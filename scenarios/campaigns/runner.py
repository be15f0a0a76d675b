"""Run a campaign on Dask: a LocalCluster sized to the machine, or an existing scheduler; resumable.

Every run is a Dask task keyed by the run's own hash. The client stores each row as it arrives
(``RunStore``), so an interrupted campaign started again runs only what is missing. A worker lost
mid-run is Dask's to handle: the scheduler gives the task to another worker, and the row is stored
once under its key. A task that Dask gives up on (the worker died on it too often) becomes an
error row like any run that raised.
"""

from __future__ import annotations

import logging
import os
import sys
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from scenarios.campaigns.execute import error_row, run_one
from scenarios.campaigns.plan import Run, axis_names, expand, select
from scenarios.campaigns.spec import Campaign
from scenarios.campaigns.store import RESULTS, RunStore, write_table
from scenarios.campaigns.summary import summarise

SUMMARY = "summary.parquet"
CLUSTER = "cluster.json"


@dataclass
class Outcome:
    """What a campaign call did: runs planned, already stored, run now; the table and the summary."""

    planned: int
    stored_before: int
    ran: int
    table: pd.DataFrame
    summary: pd.DataFrame
    paths: dict[str, Path]


def machine_workers() -> int:
    """Workers for a LocalCluster sized to the machine: one per usable core."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A Dask client: on the scheduler at ``scheduler``, or on a new LocalCluster of ``workers`` processes."""
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="20s") as client:
            yield client
        return
    with LocalCluster(n_workers=workers or machine_workers(), threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


def pending_runs(runs: list[Run], store: RunStore, retry_errors: bool = False) -> list[Run]:
    """The runs with no stored row (and those with an error row, with ``retry_errors``), each key once."""
    done = store.done()
    if retry_errors:
        done -= store.errors()
    seen: set[str] = set()
    out = []
    for run in runs:
        if run.key not in done and run.key not in seen:
            seen.add(run.key)
            out.append(run)
    return out


def _progress(total: int, initial: int, name: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="run", disable=None, file=sys.stderr,
                dynamic_ncols=True)


def _row_of(future: Any, run: Run) -> dict[str, Any]:
    """The row a task returned, or an error row when Dask could not run it (e.g. KilledWorker)."""
    try:
        row = future.result()
    except Exception as exc:  # the task itself never raises; this is the cluster failing it
        trace = "".join(traceback.format_exception(exc))
        return {"key": run.key, **error_row(f"{type(exc).__name__}: {exc}", trace)}
    return row


def execute_runs(client: Any, campaign: Campaign, pending: list[Run], store: RunStore,
                 on_row: Callable[[Run, dict], None]) -> int:
    """Submit the pending runs, store each row as it comes; returns how many were stored."""
    from dask.distributed import as_completed

    futures = {client.submit(run_one, r.key, r.data, campaign.source, campaign.measure,
                             key=f"rover-run-{r.key}", pure=False): r for r in pending}
    stored = 0
    try:
        for future in as_completed(futures):
            run = futures[future]
            row = _row_of(future, run)
            store.write(row)
            stored += 1
            on_row(run, row)
    except BaseException:
        client.cancel(list(futures))
        raise
    return stored


def worker_pids(client: Any) -> dict[str, int]:
    """The process id of every worker, by address."""
    return {addr: int(pid) for addr, pid in client.run(os.getpid).items()}


def finish(campaign: Campaign, runs: list[Run], store: RunStore) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Assemble results.parquet and summary.parquet (and summary.csv) from the stored rows."""
    table = store.table(runs)
    summary = summarise(table, axis_names(campaign), tuple(d.name for d in campaign.draws))
    paths = {"results": write_table(table, store.out_dir / RESULTS),
             "summary": write_table(summary, store.out_dir / SUMMARY)}
    csv = store.out_dir / "summary.csv"
    summary.to_csv(csv, index=False)
    paths["summary_csv"] = csv
    return table, summary, paths


def plan_record(campaign: Campaign, runs: list[Run]) -> dict[str, Any]:
    """plan.json: the campaign and every run with its key, seed, labels and settings."""
    return {"campaign": campaign.name, "source": campaign.source, "scenario": campaign.scenario,
            "runs": [{"run": r.index, "key": r.key, "seed": r.seed, "labels": r.labels,
                      "settings": r.settings} for r in runs]}


def run_campaign(campaign: Campaign, out_dir: Path, *, workers: int | None = None,
                 scheduler: str | None = None, retry_errors: bool = False,
                 on_row: Callable[[Run, dict], None] | None = None,
                 on_client: Callable[[Any], None] | None = None,
                 only: dict[str, list[str]] | None = None) -> Outcome:
    """Run what is missing of a campaign (or of the runs ``only`` selects) into ``out_dir``, then write
    the table and the summary of those runs."""
    runs = expand(campaign)
    store = RunStore(out_dir)
    store.write_plan(plan_record(campaign, runs))
    if only:
        runs = select(campaign, runs, only)
    pending = pending_runs(runs, store, retry_errors)
    unique = len({r.key for r in runs})
    before = unique - len(pending)
    ran = 0
    if pending:
        bar = _progress(unique, before, campaign.name)
        try:
            with dask_client(workers, scheduler) as client:
                if on_client is not None:
                    on_client(client)
                ran = execute_runs(client, campaign, pending, store,
                                   lambda run, row: (bar.update(1), on_row and on_row(run, row)))
        finally:
            bar.close()
    table, summary, paths = finish(campaign, runs, store)
    return Outcome(len(runs), before, ran, table, summary, paths)
