"""``rover-bench campaign FILE``: a sweep in direct mode on Dask (scenarios.campaigns), resumable.

Exit codes: 0 every run stored (and the file's require_pass_rate met), 1 the pass rate is below
require_pass_rate, 2 bad input (nothing ran), 3 some runs are error rows, 130 interrupted (run the
same command again to finish: stored runs are not repeated).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError

EXIT_PASS, EXIT_FAIL, EXIT_INPUT, EXIT_ERROR, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def add_parser(sub: Any, positive_int: Any) -> None:
    """The ``campaign`` subcommand's arguments."""
    camp = sub.add_parser("campaign", help="run a sweep of a scenario in direct mode on Dask (resumable)")
    camp.add_argument("file", type=Path, metavar="FILE", help="campaign file (.toml)")
    camp.add_argument("--out", type=Path, metavar="DIR",
                      help="output folder (default out/campaigns/NAME); holding its runs lets it resume")
    where = camp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, metavar="N",
                       help="LocalCluster worker processes (default: one per core)")
    where.add_argument("--scheduler", type=_address, metavar="ADDRESS",
                       help="run on an existing Dask scheduler instead (tcp://HOST:PORT)")
    camp.add_argument("--retry-errors", action="store_true", help="run again the runs stored as error rows")
    camp.add_argument("--only", action="append", type=_only, default=[], metavar="AXIS=V1,V2",
                      help="run (and tabulate) only the runs with these values of an axis or the seed "
                           "(repeatable)")
    camp.add_argument("--dry-run", action="store_true", help="check the file and list the runs; run nothing")


def _only(text: str) -> tuple[str, list[str]]:
    name, sep, values = text.partition("=")
    if not sep or not name or not values:
        raise argparse.ArgumentTypeError(f"{text!r}: expected AXIS=VALUE[,VALUE...], e.g. seed=0,1,2")
    return name, values.split(",")


def _address(text: str) -> str:
    """A Dask scheduler address, checked before anything is written (HOST:PORT takes tcp://)."""
    from distributed.comm.addressing import get_address_host_port

    try:
        get_address_host_port(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}; expected a scheduler address such as "
                                         "tcp://HOST:PORT (tls://, ws://, wss:// too)") from None
    return text


def _error(message: str) -> None:
    print(f"rover-bench: error: {message}", file=sys.stderr)


class _Interrupts:
    """SIGINT and SIGTERM as KeyboardInterrupt, remembered: a signal that arrives where a library
    catches the exception still stops the campaign at the next stored row."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _Interrupts:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, frame: Any) -> None:
        self.signum = signum
        raise KeyboardInterrupt(f"signal {signum}")

    def check(self) -> None:
        """Raise KeyboardInterrupt if a signal came (and was swallowed on its way)."""
        if self.signum is not None:
            raise KeyboardInterrupt(f"signal {self.signum}")


def _print_row(run: Any, row: dict, done: list[int]) -> None:
    """One line per finished run when no progress bar is shown (not a terminal)."""
    done[0] += 1
    if sys.stderr.isatty():
        return
    labels = " ".join(f"{k}={v}" for k, v in run.labels.items())
    print(f"#{done[0]} run {run.index} {row.get('status', '?')} seed={run.seed} {labels} "
          f"({row.get('wall_s', 0.0):.1f} s, {row.get('key')})", file=sys.stderr, flush=True)


def _record_cluster(out_dir: Path, client: Any) -> None:
    """cluster.json: the scheduler's address and every worker's process id (for an operator)."""
    from scenarios.campaigns.runner import CLUSTER, worker_pids

    info = {"scheduler": client.scheduler.address, "workers": worker_pids(client)}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / CLUSTER).write_text(json.dumps(info, indent=1) + "\n", encoding="utf-8")


def cmd_campaign(args: argparse.Namespace) -> int:
    """Check the campaign file, run what is missing, write the table and the summary, print pass rates."""
    from scenarios.campaigns.plan import expand, select
    from scenarios.campaigns.runner import run_campaign
    from scenarios.campaigns.spec import load_campaign

    try:
        campaign = load_campaign(args.file)
    except ConfigError as exc:
        _error(str(exc))
        return EXIT_INPUT
    out_dir = args.out or Path("out") / "campaigns" / campaign.name
    only: dict[str, list[str]] = {}
    for name, values in args.only:  # repeated on one axis: every value given
        only.setdefault(name, []).extend(values)
    try:
        runs = select(campaign, expand(campaign), only) if only else expand(campaign)
    except ConfigError as exc:
        _error(str(exc))
        return EXIT_INPUT
    if args.dry_run:
        for run in runs:
            print(f"{run.index}\t{run.key}\tseed={run.seed}\t{json.dumps(run.labels, default=str)}")
        print(f"{len(runs)} runs ({len({r.key for r in runs})} distinct); nothing was run")
        return EXIT_PASS
    done = [0]
    from scenarios.suite.provenance import Start

    start = Start()
    try:
        with _Interrupts() as interrupts:
            outcome = run_campaign(campaign, out_dir, workers=args.workers, scheduler=args.scheduler,
                                   retry_errors=args.retry_errors, only=only,
                                   on_row=lambda run, row: (_print_row(run, row, done), interrupts.check()),
                                   on_client=lambda client: _record_cluster(out_dir, client))
            interrupts.check()
    except KeyboardInterrupt:
        from scenarios.campaigns.store import RunStore

        stored = len(RunStore(out_dir).done() & {r.key for r in runs})
        _error(f"interrupted: {stored} of {len(runs)} runs stored in {out_dir}; "
               "run the same command again to finish them")
        return EXIT_INTERRUPTED
    except OSError as exc:
        _error(f"campaign {campaign.name!r}: {exc}")
        return EXIT_ERROR
    _record_and_index(out_dir, campaign, outcome, start, args, only)
    return _report(campaign, outcome)


def _record_and_index(out_dir: Path, campaign: Any, outcome: Any, start: Any, args: argparse.Namespace,
                      only: dict[str, list[str]]) -> None:
    """campaign.json (this session added) and index.html; either failing is a warning, the exit stands."""
    from scenarios.report.campaign_index import write_campaign_index_safely
    from scenarios.report.campaign_record import session_record, write_record

    try:
        write_record(out_dir, campaign, session_record(start, outcome, workers=args.workers,
                                                       scheduler=args.scheduler, only=only))
    except OSError as exc:
        print(f"rover-bench: warning: campaign.json not written in {out_dir}: {exc}", file=sys.stderr)
    index = write_campaign_index_safely(out_dir)
    if index is not None:
        outcome.paths["index"] = index


def _report(campaign: Any, outcome: Any) -> int:
    from scenarios.campaigns.summary import pass_table

    print(f"campaign {campaign.name}: {outcome.planned} runs, {outcome.stored_before} already stored, "
          f"{outcome.ran} run now")
    if not outcome.summary.empty:
        print(pass_table(outcome.summary))
    for name, path in outcome.paths.items():
        print(f"{name}: {path}")
    table = outcome.table
    errors = int((table["status"] == "error").sum()) if not table.empty else 0
    if errors:
        _error(f"{errors} run(s) raised; their rows carry the traceback (status 'error')")
        return EXIT_ERROR
    rate = float(table["passed"].mean()) if not table.empty else 0.0
    if campaign.require_pass_rate is not None and rate < campaign.require_pass_rate:
        _error(f"pass rate {rate:.1%} is below require_pass_rate {campaign.require_pass_rate:.1%}")
        return EXIT_FAIL
    return EXIT_PASS
