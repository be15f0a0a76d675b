"""Runs of a suite, each a ``rover-bench run`` child process in its own folder, up to ``jobs`` at a time.

A child is what a user would type to run that one scenario: its own bench, its own ports (the HIL
runner's are chosen free per run: TCP port 0, fresh ptys), its own result.json. Its stdout and stderr go
to ``run.log`` in its folder. A child that is killed, times out, or ends without a result.json is an
error row whose result.json the suite writes (with the log's traceback), never a pass or a missing row.

A signal to the suite (``run_all`` raises scenarios.runners.stopping.RunStopped) stops it: no run starts
any more (those left are ``notrun`` rows), every run going gets SIGTERM on its process group at once and
ends as a single run does (its onboard stopped, its result.json saying ``signal``), SIGKILL after
``KILL_GRACE_S``; the outcomes so far are returned with the stop (``Stopped``) for the reports.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scenarios.judging.results import RESULT_FILE, RunResult
from scenarios.runners.stopping import RunStopped
from scenarios.suite.plan import PlannedRun, child_args
from scenarios.suite.provenance import Start, provenance
from scenarios.suite.results import write_result

LOG_FILE = "run.log"
"""The child's stdout and stderr, in its run folder."""
CHILD_EXITS = {0: "pass", 1: "fail"}
"""A child's exit code as a verdict; any other is an error (3: the runner raised; a signal: killed)."""
KILL_GRACE_S = 30.0
"""Wall seconds a run has after SIGTERM to stop its onboard, finish its recording and write its result."""
NOT_RUN = "notrun"
"""The verdict of a run the suite never started (it was stopped first)."""


@dataclass
class Outcome:
    """How one run ended: verdict (pass, fail, error), its result, its log and times."""

    run: PlannedRun
    folder: Path
    command: list[str]
    verdict: str = "error"
    exit_code: int | None = None
    result: RunResult | None = None
    error: str | None = None
    traceback: str = ""
    process_wall_s: float = 0.0
    started_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def wall_s(self) -> float:
        """The run's own time (its result's duration_wall_s), else the child's whole time."""
        if self.result is not None and self.result.duration_wall_s > 0:
            return self.result.duration_wall_s
        return self.process_wall_s


class Children:
    """The child processes running now (to stop them all on Ctrl-C)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._procs: set[subprocess.Popen[bytes]] = set()
        self.stopping = False

    def add(self, proc: subprocess.Popen[bytes]) -> None:
        with self._lock:
            self._procs.add(proc)
            late = self.stopping
        if late:  # started as the suite was being stopped
            stop(proc)

    def discard(self, proc: subprocess.Popen[bytes]) -> None:
        with self._lock:
            self._procs.discard(proc)

    def stop_all(self) -> None:
        """Stop every child's process group (the child and the onboard it started), all at once."""
        with self._lock:
            self.stopping = True
            procs = list(self._procs)
        for proc in procs:
            _signal_group(proc, signal.SIGTERM)
        deadline = time.monotonic() + KILL_GRACE_S
        for proc in procs:
            try:
                proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal_group(proc, signal.SIGKILL)
                proc.wait()


def _signal_group(proc: subprocess.Popen[bytes], sig: signal.Signals) -> bool:
    """Send sig to the child's process group; False when it is gone."""
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        return False
    return True


def stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM the child's process group, SIGKILL it if it is still there after a grace time."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        if not _signal_group(proc, sig):
            return
        try:
            proc.wait(KILL_GRACE_S)
            return
        except subprocess.TimeoutExpired:
            continue


def run_child(run: PlannedRun, folder: Path, options: dict[str, Any], timeout_s: float | None,
              children: Children, t0: float) -> Outcome:
    """Run one child to its end (or its timeout) and read its verdict."""
    command = [sys.executable, "-m", "scenarios.cli.main", *child_args(run, folder, options)]
    outcome = Outcome(run, folder, command)
    if children.stopping:
        return not_run(outcome, "the suite was stopped before it started")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / RESULT_FILE).unlink(missing_ok=True)  # a result left by an earlier run is not this run's
    start = Start()
    outcome.started_s = start.monotonic - t0
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with open(folder / LOG_FILE, "wb") as log:
        proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True, env=env)
        children.add(proc)
        try:
            outcome.exit_code = proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            stop(proc)
            outcome.error = f"timed out after {timeout_s:g} s (--timeout); the run was stopped"
            outcome.exit_code = proc.returncode
        finally:
            children.discard(proc)
    outcome.process_wall_s = time.monotonic() - start.monotonic
    _judge(outcome, start, children.stopping)
    return outcome


def not_run(outcome: Outcome, why: str) -> Outcome:
    """A run the suite did not start: verdict ``notrun``, no folder, no result."""
    outcome.verdict, outcome.error = NOT_RUN, f"not run: {why}"
    return outcome


def _read_result(path: Path) -> RunResult | None:
    """The child's result.json; None when it left none or only the provisional one (it was killed)."""
    if not path.is_file():
        return None
    data = json.loads(path.read_text(encoding="utf-8"))
    return None if data.get("provisional") else RunResult.from_dict(data)


def _judge(outcome: Outcome, start: Start, interrupted: bool) -> None:
    """The verdict from the child's exit code and result.json; an error result written when it left none.

    A run stopped with the suite keeps its own result.json (it says ``signal``) when it wrote one."""
    path = outcome.folder / RESULT_FILE
    if outcome.error is None or interrupted:
        try:
            outcome.result = _read_result(path)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            outcome.error = f"result.json unreadable: {exc}"
    finished = outcome.result is not None and outcome.exit_code in CHILD_EXITS
    if outcome.error is None and interrupted and not finished:
        outcome.error = "stopped: the suite was interrupted"
    code = outcome.exit_code
    if outcome.result is not None and code in CHILD_EXITS:
        outcome.verdict = CHILD_EXITS[code]
        return
    outcome.verdict = "error"
    if outcome.result is not None and outcome.result.error:
        outcome.error = outcome.result.error
    outcome.error = outcome.error or _exit_text(code)
    outcome.traceback = traceback_of(outcome.folder / LOG_FILE)
    if outcome.result is None:
        run = outcome.run
        scenario = run.scenario
        outcome.result = RunResult.judge(scenario.name, scenario.seed, scenario.mode, [], metrics={},
                                         outputs={}, duration_wall_s=outcome.process_wall_s,
                                         error=outcome.error, seeds=scenario.seeds())
        write_result(outcome.result, outcome.folder, provenance(run.scenario, start, overrides=run.overrides))


def _exit_text(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"the run was killed by {name} and wrote no result"
    return f"the run ended with exit code {code} and wrote no result"


def traceback_of(log: Path, lines: int = 60) -> str:
    """The last traceback in a run's log, else its last lines."""
    try:
        text = log.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""
    at = text.rfind("Traceback (most recent call last):")
    tail = text[at:] if at >= 0 else "\n".join(text.splitlines()[-lines:])
    return tail[-20_000:]


class Stopped(Exception):
    """The suite was stopped by a signal: the outcomes of every run so far (``notrun`` for those that never
    started), in the runs' order, and the stop."""

    def __init__(self, outcomes: list[Outcome], stop: RunStopped) -> None:
        super().__init__(str(stop))
        self.outcomes, self.stop = outcomes, stop


def run_all(runs: Sequence[PlannedRun], out_dir: Path, *, jobs: int, speed: float,
            options: dict[str, Any], timeout_s: float | None,
            on_done: Callable[[Outcome], None]) -> list[Outcome]:
    """Every run, up to ``jobs`` at once, the longest first; outcomes in the runs' order (Stopped on a
    signal, with the outcomes so far)."""
    children = Children()
    t0 = time.monotonic()
    order = sorted(range(len(runs)), key=lambda i: -runs[i].cost_s(speed))
    outcomes: dict[int, Outcome] = {}
    pool = ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="suite-run")
    futures: dict[Future[Outcome], int] = {}
    try:
        for i in order:
            futures[pool.submit(run_child, runs[i], out_dir / runs[i].name, options, timeout_s, children,
                                t0)] = i
        for future in as_completed(futures):
            outcome = future.result()
            outcomes[futures[future]] = outcome
            on_done(outcome)
    except BaseException as exc:  # a signal (RunStopped), Ctrl-C, a bug: no orphan runs
        pool.shutdown(wait=False, cancel_futures=True)  # no run starts any more
        children.stop_all()
        pool.shutdown(wait=True)
        if not isinstance(exc, RunStopped):
            raise
        raise Stopped(_stopped_outcomes(runs, out_dir, options, futures, outcomes, on_done), exc) from None
    finally:
        pool.shutdown(wait=True)
    return [outcomes[i] for i in range(len(runs))]


def _stopped_outcomes(runs: Sequence[PlannedRun], out_dir: Path, options: dict[str, Any],
                      futures: dict[Future[Outcome], int], outcomes: dict[int, Outcome],
                      on_done: Callable[[Outcome], None]) -> list[Outcome]:
    """Every run's outcome once the suite stopped: the finished, the stopped, the never started."""
    for future, i in futures.items():
        if i in outcomes or future.cancelled():
            continue
        outcomes[i] = future.result()
        if outcomes[i].verdict != NOT_RUN:
            on_done(outcomes[i])
    return [outcomes.get(i) or _never_started(run, out_dir / run.name, options) for i, run in enumerate(runs)]


def _never_started(run: PlannedRun, folder: Path, options: dict[str, Any]) -> Outcome:
    command = [sys.executable, "-m", "scenarios.cli.main", *child_args(run, folder, options)]
    return not_run(Outcome(run, folder, command), "the suite was stopped before it started")
