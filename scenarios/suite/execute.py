"""Runs of a suite, each a ``rover-bench run`` child process in its own folder, up to ``jobs`` at a time.

A child is what a user would type to run that one scenario: its own bench, its own ports (the HIL
runner's are chosen free per run: TCP port 0, fresh ptys), its own result.json. Its stdout and stderr go
to ``run.log`` in its folder. A child that is killed, times out, or ends without a result.json is an
error row whose result.json the suite writes (with the log's traceback), never a pass or a missing row.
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
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scenarios.judging.results import RESULT_FILE, RunResult
from scenarios.suite.plan import PlannedRun, child_args
from scenarios.suite.provenance import Start, provenance
from scenarios.suite.results import write_result

LOG_FILE = "run.log"
"""The child's stdout and stderr, in its run folder."""
CHILD_EXITS = {0: "pass", 1: "fail"}
"""A child's exit code as a verdict; any other is an error (3: the runner raised; a signal: killed)."""
KILL_GRACE_S = 5.0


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

    def discard(self, proc: subprocess.Popen[bytes]) -> None:
        with self._lock:
            self._procs.discard(proc)

    def stop_all(self) -> None:
        """Stop every child's process group (the child and the onboard it started)."""
        self.stopping = True
        with self._lock:
            procs = list(self._procs)
        for proc in procs:
            stop(proc)


def stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM the child's process group, SIGKILL it if it is still there after a grace time."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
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


def _judge(outcome: Outcome, start: Start, interrupted: bool) -> None:
    """The verdict from the child's exit code and result.json; an error result written when it left none."""
    path = outcome.folder / RESULT_FILE
    if outcome.error is None and interrupted:
        outcome.error = "stopped: the suite was interrupted"
    if path.is_file() and outcome.error is None:
        try:
            outcome.result = RunResult.from_dict(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            outcome.error = f"result.json unreadable: {exc}"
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


def run_all(runs: Sequence[PlannedRun], out_dir: Path, *, jobs: int, speed: float,
            options: dict[str, Any], timeout_s: float | None,
            on_done: Callable[[Outcome], None]) -> list[Outcome]:
    """Every run, up to ``jobs`` at once, the longest first; outcomes in the runs' order."""
    children = Children()
    t0 = time.monotonic()
    order = sorted(range(len(runs)), key=lambda i: -runs[i].cost_s(speed))
    outcomes: dict[int, Outcome] = {}
    pool = ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="suite-run")
    try:
        futures = {pool.submit(run_child, runs[i], out_dir / runs[i].name, options, timeout_s, children,
                               t0): i for i in order}
        for future in as_completed(futures):
            outcome = future.result()
            outcomes[futures[future]] = outcome
            on_done(outcome)
    except BaseException:  # Ctrl-C, SIGTERM (the suite's handler raises SystemExit): no orphan runs
        children.stop_all()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True)
    return [outcomes[i] for i in range(len(runs))]
