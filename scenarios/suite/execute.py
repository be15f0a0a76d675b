"""Runs of a suite, each a ``rover-bench run`` child process in its own folder, up to ``jobs`` at a time.

A child is what a user would type to run that one scenario: its own bench, its own ports (the HIL
runner's are chosen free per run: TCP port 0, fresh ptys), its own result.json. Its stdout and stderr go
to ``run.log`` in its folder. A child that is killed, times out, or ends without a result.json is an
error row whose result.json the suite writes (with the log's traceback), never a pass or a missing row.
How the children start (forked from the suite with the run's modules imported, or a fresh interpreter)
is scenarios.suite.start; the suite itself is one thread that starts, watches and judges them.

A signal to the suite (``run_all`` raises scenarios.runners.stopping.RunStopped) stops it: no run starts
any more (those left are ``notrun`` rows), every run going gets SIGTERM on its process group at once and
ends as a single run does (its onboard stopped, its result.json saying ``signal``), SIGKILL after
``KILL_GRACE_S``; the outcomes so far are returned with the stop (``Stopped``) for the reports.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scenarios.judging.results import RESULT_FILE, RunResult
from scenarios.runners.stopping import RunStopped
from scenarios.suite.plan import PlannedRun, child_args
from scenarios.suite.provenance import Start, provenance
from scenarios.suite.results import write_result
from scenarios.suite.start import (
    POLL_S,
    Process,
    command_of,
    preload,
    result_written,
    signal_group,
    signals_blocked,
    start_child,
    start_method,
    wait_any,
)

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


@dataclass
class Going:
    """A run whose child is alive: its process, its result pipe, its deadline and its stop."""

    index: int
    outcome: Outcome
    start: Start
    proc: Process
    result_fd: int | None
    deadline: float | None
    exit_fd: int | None = None
    result_at: float | None = None
    kill_at: float | None = None
    """When SIGKILL is due: SIGTERM was sent (its timeout, the suite stopped)."""

    def holds_slot(self, overlap: bool) -> bool:
        """Whether it counts against ``jobs``: until its result is final, or until it ends without overlap."""
        return self.result_at is None or not overlap

    def fds(self) -> list[int]:
        """What to wait on: its result pipe until it said, its exit."""
        return [fd for fd in (self.result_fd, self.exit_fd) if fd is not None]

    def close(self) -> None:
        """Its descriptors closed."""
        for fd in (self.result_fd, self.exit_fd):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.result_fd = self.exit_fd = None


def _exit_fd(pid: int) -> int | None:
    """A descriptor readable once the process ends (Linux pidfd), else None (the suite polls)."""
    try:
        return os.pidfd_open(pid)
    except (AttributeError, OSError):
        return None


def start_run(index: int, run: PlannedRun, folder: Path, options: dict[str, Any], timeout_s: float | None,
              t0: float, method: str, going: Sequence[Going]) -> Going:
    """Start one run's child (``fork`` when the suite still can, else ``exec``) in its cleared folder."""
    args = child_args(run, folder, options)
    outcome = Outcome(run, folder, command_of(args))
    folder.mkdir(parents=True, exist_ok=True)
    (folder / RESULT_FILE).unlink(missing_ok=True)  # a result left by an earlier run is not this run's
    start = Start()
    outcome.started_s = start.monotonic - t0
    used = start_method() if method == "fork" else "exec"
    held = [fd for g in going for fd in g.fds()]  # the suite's ends of the other runs' pipes
    proc, fd = start_child(used, args, folder / LOG_FILE, held)
    outcome.extra["start"] = used
    deadline = None if timeout_s is None else start.monotonic + timeout_s
    return Going(index, outcome, start, proc, fd, deadline, _exit_fd(proc.pid))


def tend(g: Going, timeout_s: float | None) -> bool:
    """Look at a run: its result said, its timeout (SIGTERM, then SIGKILL after KILL_GRACE_S); True once it
    ended (judged)."""
    now = time.monotonic()
    if g.result_fd is not None and result_written(g.result_fd):
        if os.read(g.result_fd, 1):
            g.result_at = now
        os.close(g.result_fd)
        g.result_fd = None
    if g.deadline is not None and now >= g.deadline and g.kill_at is None:
        g.outcome.error = f"timed out after {timeout_s:g} s (--timeout); the run was stopped"
        signal_group(g.proc, signal.SIGTERM)
        g.kill_at = now + KILL_GRACE_S
    elif g.kill_at is not None and now >= g.kill_at:
        signal_group(g.proc, signal.SIGKILL)
        g.kill_at = float("inf")
    if g.proc.poll() is None:
        return False
    finish(g, interrupted=False)
    return True


def finish(g: Going, interrupted: bool) -> None:
    """A run whose child ended: its times, its verdict (from its exit code and result.json)."""
    outcome = g.outcome
    outcome.exit_code = g.proc.poll()
    outcome.process_wall_s = time.monotonic() - g.start.monotonic
    if g.result_at is not None:
        outcome.extra["result_s"] = g.result_at - g.start.monotonic
    g.close()
    _judge(outcome, g.start, interrupted)


def stop_all(going: Sequence[Going]) -> None:
    """Stop every run going at once (SIGTERM on each process group, SIGKILL after KILL_GRACE_S) and judge
    each as stopped with the suite."""
    for g in going:
        signal_group(g.proc, signal.SIGTERM)
    deadline = time.monotonic() + KILL_GRACE_S
    while any(g.proc.poll() is None for g in going) and time.monotonic() < deadline:
        time.sleep(POLL_S)
    for g in going:
        if g.proc.poll() is None:
            signal_group(g.proc, signal.SIGKILL)
            g.proc.wait()
        finish(g, interrupted=True)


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
            on_done: Callable[[Outcome], None], method: str | None = None) -> list[Outcome]:
    """Every run, up to ``jobs`` at once, the longest first; outcomes in the runs' order (Stopped on a
    signal, with the outcomes so far). ``method``: how the children start (scenarios.suite.start; default
    ``fork`` where it can, the runs' modules imported here first). In a suite of direct runs only, a run
    frees its job once its result.json is final: the next run starts while it draws its report."""
    t0 = time.monotonic()
    method = method or start_method()
    overlap = all(r.scenario.mode == "direct" for r in runs)
    waiting = deque(sorted(range(len(runs)), key=lambda i: -runs[i].cost_s(speed)))
    going: dict[int, Going] = {}
    outcomes: dict[int, Outcome] = {}
    try:
        if method == "fork":  # a signal here stops the suite before any run starts
            preload({r.scenario.mode for r in runs})
        while waiting or going:
            with signals_blocked():  # a child is started and registered, or not started
                while waiting and sum(g.holds_slot(overlap) for g in going.values()) < jobs:
                    i = waiting.popleft()
                    going[i] = start_run(i, runs[i], out_dir / runs[i].name, options, timeout_s, t0, method,
                                         list(going.values()))
            wait_any([fd for g in going.values() for fd in g.fds()])  # a signal stops the suite here
            with signals_blocked():
                for i in [i for i, g in going.items() if tend(g, timeout_s)]:
                    outcomes[i] = going.pop(i).outcome
                    on_done(outcomes[i])
    except BaseException as exc:  # a signal (RunStopped), Ctrl-C, a bug: no orphan runs
        stopped = list(going.values())
        stop_all(stopped)
        for g in stopped:
            outcomes[g.index] = g.outcome
            on_done(g.outcome)
        if not isinstance(exc, RunStopped):
            raise
        raise Stopped([outcomes.get(i) or _never_started(run, out_dir / run.name, options)
                       for i, run in enumerate(runs)], exc) from None
    return [outcomes[i] for i in range(len(runs))]


def _never_started(run: PlannedRun, folder: Path, options: dict[str, Any]) -> Outcome:
    return not_run(Outcome(run, folder, command_of(child_args(run, folder, options))),
                   "the suite was stopped before it started")
