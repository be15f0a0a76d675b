"""``rover-bench run A B C`` and ``rover-bench run --suite FILE``: check every run, run them in parallel
child processes, then write suite.json and junit.xml and print the summary table.

Exit codes: 0 every run passed, 1 a run failed, 2 bad input (nothing ran, no run folder made), 3 a run
could not run (crash, timeout; 3 wins over 1); stopped by a signal, 128 + its number (130 SIGINT, 143
SIGTERM), with suite.json and junit.xml written (the runs stopped as error rows, the others not run).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from scenarios.runners.stopping import SIGNALS, RunStopped
from scenarios.suite.execute import Outcome, Stopped, run_all
from scenarios.suite.junit import suite_junit
from scenarios.suite.overrides import parse_sets
from scenarios.suite.plan import PlannedRun, plan_runs
from scenarios.suite.provenance import Start
from scenarios.suite.report import (
    JUNIT_FILE,
    SUITE_FILE,
    Progress,
    final_line,
    suite_document,
    summary_table,
)
from scenarios.suite.spec import RunEntry, Suite, load_suite

EXIT_INPUT = 2


def _terminated(signum: int, frame: object) -> None:
    """The first SIGTERM or SIGINT stops the suite (run_all stops the runs); later ones change nothing."""
    for sig in SIGNALS:
        signal.signal(sig, _ignored)
    raise RunStopped(signum)


def _ignored(signum: int, frame: object) -> None:
    """A signal while the suite is already stopping its runs."""


def _error(message: str) -> None:
    print(f"rover-bench: error: {message}", file=sys.stderr)


def suite_of(args: argparse.Namespace) -> Suite:
    """The suite file named by --suite, or the scenarios given on the command line as one suite."""
    if args.suite is not None and args.scenarios:
        raise ConfigError("give either scenarios or --suite, not both")
    if args.suite is not None:
        return load_suite(args.suite)
    if not args.scenarios:
        raise ConfigError("run: give a scenario (library name or .toml file), several, or --suite FILE")
    return Suite("run", "", "command line", tuple(RunEntry(scenario=s) for s in args.scenarios))


def child_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options every run's child gets; ConfigError for those a suite cannot share between runs."""
    if args.telemetry_to:
        raise ConfigError("--telemetry-to: applies to one run only (several runs would mix on one link)")
    if args.command_port:
        raise ConfigError("--command-port: applies to one run only (runs in parallel cannot share a port)")
    return {"--speed": args.speed, "--attitude": None if args.attitude == "can" else args.attitude,
            "--key-file": None if args.key_file is None else checked_key(args.key_file)}


def checked_key(path: Path) -> Path:
    """The --key-file, read and parsed once here (a bad key is bad input, not an error of every run)."""
    from estimator.protocols.telemetry.keys import load_key_file

    try:
        load_key_file(path)    # owner-only mode, ASCII, long and random enough (keys.py)
    except ConfigError as exc:
        raise ConfigError(f"--key-file {path}: {exc}") from None
    return path.resolve()


def prepare(args: argparse.Namespace) -> tuple[Suite, list[PlannedRun], dict[str, Any], int]:
    """Everything checked before any run starts (the CLI checked the output paths): the suite, every
    run's scenario, the options, the jobs."""
    suite = suite_of(args)
    runs = plan_runs(suite.entries, sets=parse_sets(args.set), seed=args.seed, mode=args.mode)
    if args.attitude != "can":
        hil = [r.name for r in runs if r.scenario.mode != "hil"]
        if hil:
            raise ConfigError(f"--attitude {args.attitude}: applies to HIL runs only ({', '.join(hil)} "
                              "run in direct mode)")
    unknown = sorted(set(suite.known_failures) - {r.name for r in runs})
    if unknown:
        raise ConfigError(f"{suite.source}: known_failures names no run of the suite: {', '.join(unknown)}; "
                          f"the runs: {', '.join(r.name for r in runs)}")
    options = child_options(args)
    jobs = args.jobs or min(os.cpu_count() or 1, len(runs))
    return suite, runs, options, max(1, min(jobs, len(runs)))


def run_suite(args: argparse.Namespace) -> int:
    """Check, run, report; the exit code."""
    try:
        suite, runs, options, jobs = prepare(args)
    except ConfigError as exc:
        _error(str(exc))
        return EXIT_INPUT
    host = Start()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    print(f"suite {suite.name}: {len(runs)} run{'s' if len(runs) != 1 else ''} on {jobs} "
          f"job{'s' if jobs != 1 else ''} -> {out}", flush=True)
    progress = Progress(len(runs))
    previous = {sig: signal.getsignal(sig) for sig in SIGNALS}

    def done(outcome: Outcome) -> None:
        mark_known(outcome, suite.known_failures)
        progress.finished(outcome)
    stop: RunStopped | None = None
    try:
        for sig in SIGNALS:
            signal.signal(sig, _terminated)
        outcomes = run_all(runs, out, jobs=jobs, speed=args.speed, options=options,
                           timeout_s=args.timeout, on_done=done)
    except Stopped as stopped:
        outcomes, stop = stopped.outcomes, stopped.stop
        _error(f"stopped by {stop.name}: the runs going were stopped, the others not run")
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        progress.close()
    wall_s = time.monotonic() - host.monotonic
    return write_reports(suite, outcomes, out, wall_s, host, args.junit, jobs, stop)


def mark_known(outcome: Outcome, known: Mapping[str, str]) -> None:
    """A known failure's verdict: ``xfail`` when it failed its criteria, ``xpass`` when it passed."""
    reason = known.get(outcome.run.name)
    if reason is None or outcome.verdict not in ("pass", "fail"):
        return
    outcome.extra["known_failure"] = reason
    outcome.verdict = "xfail" if outcome.verdict == "fail" else "xpass"


def write_reports(suite: Suite, outcomes: Sequence[Outcome], out: Path, wall_s: float, host: Start,
                  junit: Path | None, jobs: int, stop: RunStopped | None = None) -> int:
    """suite.json, junit.xml (and a copy at --junit), the summary table; returns the exit code."""
    from scenarios.judging.results import dumps

    head = {"name": suite.name, "description": suite.description, "source": suite.source, "jobs": jobs,
            "out": str(out)}
    document = suite_document(outcomes, head, wall_s, host.host())
    if stop is not None:
        document.update(verdict="error", exit_code=stop.exit_code, stopped_by=stop.name)
    (out / SUITE_FILE).write_text(dumps(document) + "\n", encoding="utf-8")
    xml = suite_junit(outcomes, suite.name, wall_s)
    (out / JUNIT_FILE).write_text(xml, encoding="utf-8")
    if junit is not None:
        junit.parent.mkdir(parents=True, exist_ok=True)
        junit.write_text(xml, encoding="utf-8")
    from scenarios.report.index import write_index_safely

    index = write_index_safely(out, document)  # DIR/index.html, the reports of the error rows
    if index is not None:
        print(f"index: {index}")
    print(summary_table(outcomes))
    print(final_line(outcomes, wall_s, out))
    return int(document["exit_code"])
