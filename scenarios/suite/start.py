"""How a suite starts a run's child process: forked from the suite with the run's modules already imported
(``fork``), or a fresh interpreter running the run's command (``exec``).

Either way the child is its own process in its own session (its process group: the child and the onboard
it starts), its stdout and stderr in its ``run.log``, its stdin /dev/null, and it runs
``scenarios.cli.main.main`` on the run's arguments, the command a user would type; a crash, a hang or a
signal ends that child alone, and the suite reads its exit status and its result.json as before.

``fork`` saves each child the interpreter's start, the imports (numpy, SciPy, PyBullet, the onboard,
matplotlib: seconds under load) and the interpreter's teardown: the suite imports them once (``preload``,
PyBullet imported, never connected), then forks its single thread for each run. The forked child resets
the suite's signal handlers, joins its own threads, runs its exit handlers, flushes its output and ends
with ``os._exit``. A suite with another thread alive, a system without ``fork``, or
``ROVER_BENCH_SUITE_START=exec`` starts fresh interpreters instead.

A child says when its result.json is final by writing to the file descriptor named by
``ROVER_BENCH_RESULT_FD`` (scenarios.cli.main), before it draws its report: a suite of direct runs then
starts its next run while that report is drawn (scenarios.suite.execute).
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import os
import select
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from scenarios.runners.stopping import SIGNALS

RESULT_FD_ENV = "ROVER_BENCH_RESULT_FD"
"""A run's child writes one byte to this file descriptor once its result.json is final (the command's
side: scenarios.cli.result_file)."""
START_ENV = "ROVER_BENCH_SUITE_START"
"""``exec`` makes a suite start every run as a fresh interpreter (the default is ``fork`` where it can)."""
RUNNER_MODULES = {"direct": "scenarios.runners.direct", "hil": "scenarios.runners.hil"}
"""What a run of each mode imports first (its runner: the world, PyBullet, the onboard)."""
PRELOAD = ("scenarios.cli.main", "scenarios.cli.result_file", "scenarios.runners.link",
           "scenarios.report.run_report", "scenarios.report.figures", "matplotlib.backends.backend_agg",
           "PIL.Image", "PIL.PngImagePlugin")
"""What every run imports besides its runner: the command, its recorder, its report (matplotlib, Pillow)."""
POLL_S = 0.05
"""How often a waiting suite looks at its children (a child's exit or its result is seen this late)."""
_MAIN = "scenarios.cli.main"


def start_method() -> str:
    """``fork`` or ``exec``: how the suite starts its runs (``fork`` needs os.fork and one thread alive)."""
    if os.environ.get(START_ENV, "").strip().lower() == "exec" or not hasattr(os, "fork"):
        return "exec"
    return "fork" if threading.active_count() == 1 else "exec"


def command_of(args: Sequence[str]) -> list[str]:
    """The child's command line, as ``exec`` runs it and as suite.json records it."""
    return [sys.executable, "-m", _MAIN, *args]


def preload(modes: Iterable[str]) -> list[str]:
    """Import what the runs of these modes import, once, in the suite (silenced); the modules that failed
    to import (their runs import them again and fail there, in their own rows)."""
    import importlib

    failed = []
    with _silenced():
        for name in (*PRELOAD, *(RUNNER_MODULES[m] for m in sorted(set(modes)) if m in RUNNER_MODULES)):
            try:
                importlib.import_module(name)
            except Exception:  # the run itself imports it again and reports the error in its row
                failed.append(name)
    return failed


@contextlib.contextmanager
def _silenced() -> Iterator[None]:
    """stdout and stderr on /dev/null for the with-block (PyBullet says its build time on stderr when
    imported: a run's log has it, the suite's terminal need not)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        _flush_c_stdio()
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(null)


def _flush_c_stdio() -> None:
    """fflush(NULL): what a C library (PyBullet) printed and still buffers (os._exit would drop it)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def signals_blocked() -> Iterator[None]:
    """SIGTERM and SIGINT held back for the with-block (a child forked and registered, or neither)."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class ForkedProcess:
    """A forked child as subprocess.Popen shows one: ``pid``, ``poll``, ``wait``, ``returncode``."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        """Its exit code (negative: the signal that killed it), None while it runs."""
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:  # reaped elsewhere: it is gone, how it ended is not known
                self.returncode = -signal.SIGKILL
                return self.returncode
            if pid == self.pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Its exit code once it ends (subprocess.TimeoutExpired after ``timeout`` seconds)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(str(self.pid), timeout or 0.0)
            time.sleep(POLL_S)
        assert self.returncode is not None
        return self.returncode


Process = ForkedProcess | subprocess.Popen
"""A run's child, however it was started."""


def signal_group(proc: Process, sig: int) -> bool:
    """Send sig to the child's process group (the child itself if it has not made its session yet);
    False when it is gone."""
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        if proc.poll() is not None:
            return False
        try:
            os.kill(proc.pid, sig)  # forked an instant ago: still in the suite's group, its signals held
        except ProcessLookupError:
            return False
    except PermissionError:
        return False
    return True


def start_child(method: str, args: Sequence[str], log: Path, close_fds: Sequence[int] = ()
                ) -> tuple[Process, int]:
    """Start one run's child by ``method``: the process and the read end of its result pipe."""
    read_fd, write_fd = os.pipe()
    try:
        if method == "fork":
            proc: Process = _fork(args, log, write_fd, (*close_fds, read_fd))
        else:
            proc = _exec(args, log, write_fd)
    except BaseException:
        os.close(read_fd)
        raise
    finally:
        os.close(write_fd)
    return proc, read_fd


def _exec(args: Sequence[str], log: Path, result_fd: int) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1", **{RESULT_FD_ENV: str(result_fd)})
    with open(log, "wb") as out:
        return subprocess.Popen(command_of(args), stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True, env=env,
                                pass_fds=(result_fd,), preexec_fn=_unblock_signals)  # held by signals_blocked


def _unblock_signals() -> None:
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)


def _fork(args: Sequence[str], log: Path, result_fd: int, close_fds: Sequence[int]) -> ForkedProcess:
    sys.stdout.flush()
    sys.stderr.flush()
    _flush_c_stdio()
    with signals_blocked():
        pid = os.fork()
        if pid == 0:  # the child: never returns
            _child(list(args), log, result_fd, close_fds)
    return ForkedProcess(pid)


def _child(args: list[str], log: Path, result_fd: int, close_fds: Sequence[int]) -> None:
    """The forked child: its own session, output and signals, then the run's command; ends the process."""
    code = 70  # EX_SOFTWARE: the child failed before the command ran
    try:
        os.setsid()
        signal.signal(signal.SIGTERM, signal.SIG_DFL)  # as a fresh interpreter has them
        signal.signal(signal.SIGINT, signal.default_int_handler)
        for fd in close_fds:
            with contextlib.suppress(OSError):
                os.close(fd)
        _redirect(log)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)
        os.environ.update(PYTHONUNBUFFERED="1", **{RESULT_FD_ENV: str(result_fd)})
        import importlib

        cli = importlib.import_module(_MAIN)  # by name, as `python -m` runs it: the CLI is above the suite
        sys.argv = [str(cli.__file__), *args]
        code = int(cli.main(args))
    except SystemExit as exc:
        code = _exit_code(exc)
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:
        _end(code)


def _exit_code(exc: SystemExit) -> int:
    if exc.code is None or isinstance(exc.code, int):
        return int(exc.code or 0)
    print(exc.code, file=sys.stderr)
    return 1


def _redirect(log: Path) -> None:
    """stdin from /dev/null, stdout and stderr to the run's log, line-buffered."""
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.close(null)
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    sys.stdin = open(0, closefd=False)  # noqa: SIM115 - the process's stdin for its whole life
    sys.stdout = open(1, "w", buffering=1, encoding="utf-8", errors="backslashreplace", closefd=False)  # noqa: SIM115
    sys.stderr = open(2, "w", buffering=1, encoding="utf-8", errors="backslashreplace", closefd=False)  # noqa: SIM115


def _end(code: int) -> None:
    """End the forked child as an interpreter ends (its threads joined, its exit handlers run, its output
    flushed) without tearing its modules down; never returns."""
    try:
        me = threading.current_thread()
        for thread in threading.enumerate():
            if thread is not me and not thread.daemon:
                thread.join()
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
        _flush_c_stdio()
    finally:
        os._exit(code & 0xFF if code >= 0 else 1)


def result_written(fd: int) -> bool:
    """True once the child wrote to (or closed) its result pipe; never blocks."""
    ready, _, _ = select.select([fd], [], [], 0)
    return bool(ready)


def wait_any(fds: Sequence[int], timeout_s: float = POLL_S) -> None:
    """Sleep until a result pipe is readable or ``timeout_s`` passed."""
    if fds:
        select.select(list(fds), [], [], timeout_s)
    else:
        time.sleep(timeout_s)
