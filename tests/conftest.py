"""Shared test set-up: Qt offscreen, derandomised hypothesis, and a leak check on every test.

No thread, child process or open file descriptor (port, pty, socket) may outlive a test: the
autouse fixture below fails the test that leaked one.
"""

import atexit
import gc
import os
import shutil
import tempfile
import threading
import time
from pathlib import Path

import pytest
from hypothesis import settings

from tests.clocks import WallClock

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
tempfile.gettempdir()  # fixed before $TMPDIR changes: pytest's own folders stay where pytest puts them
SESSION_DIR = Path(tempfile.mkdtemp(prefix="rover-tests-"))
"""This process's folder, removed at its end (an xdist worker's lies inside the controller's)."""
atexit.register(shutil.rmtree, SESSION_DIR, ignore_errors=True)
STATE_HOME = SESSION_DIR / "state"
"""The tests' $XDG_STATE_HOME (rover-gse's sequence state and session archives): never the user's own."""
CHILD_TMP = SESSION_DIR / "tmp"
"""The child processes' $TMPDIR: what a child killed on purpose (SIGKILL, a power cut) cannot remove
itself, its devices' pty folder or a campaign's run folder, goes with the session's folder."""
for _folder, _variable in ((STATE_HOME, "XDG_STATE_HOME"), (CHILD_TMP, "TMPDIR")):
    _folder.mkdir()
    os.environ[_variable] = str(_folder)

settings.register_profile("bench", derandomize=True, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "bench"))

GRACE_S = 3.0
LEAK_KINDS = ("socket:", "pipe:", "/dev/pts", "ptmx")
"""Descriptors a test must not leave open: sockets, pipes and ptys (ports and their threads' wakers)."""


def _children() -> set[str]:
    """Pids of this process's live child processes."""
    pid = os.getpid()
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return set(f.read().split())
    except OSError:
        return set()


def _fds() -> set[str]:
    """Descriptions of this process's open file descriptors (what they point at)."""
    out = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            out.add(f"{fd}->{os.readlink(f'/proc/self/fd/{fd}')}")
        except OSError:
            continue
    return out


def _leaks(threads: set, children: set, fds: set) -> list[str]:
    """What is alive now that was not before the test."""
    out = [f"thread {t.name}" for t in threading.enumerate() if t not in threads and t.is_alive()]
    out += [f"child process {p}" for p in _children() - children]
    out += [f"fd {d}" for d in _fds() - fds if any(k in d for k in LEAK_KINDS)]
    return out


PACED_GROUP = "paced"
"""The xdist group of the tests marked ``paced`` (the bench against the wall clock): they run one at a
time, on one worker, so that no two of them share the machine's cores."""


def _module_scoped(item: pytest.Item) -> bool:
    """Whether a test uses a fixture that lives longer than one test (module, class or package scope)."""
    info = getattr(item, "_fixtureinfo", None)
    defs = info.name2fixturedefs.values() if info is not None else ()
    return any(d and d[-1].scope in ("module", "class", "package") for d in defs)


def _rank(item: pytest.Item) -> int:
    """Scheduling rank: paced tests first, then whole-scenario (slow) runs and the modules that share
    a module-scoped fixture (one unit of work each under xdist), then the rest."""
    if item.get_closest_marker("paced"):
        return 0
    return 1 if item.get_closest_marker("slow") or _module_scoped(item) else 2


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Groups for ``--dist loadgroup`` (setup.cfg): the paced tests in one, and the tests of a module
    that shares a module-scoped fixture in one (built once, not once per worker); longest first, so
    that the last minutes are not one worker running a whole scenario while the other idles."""
    for item in items:
        if item.get_closest_marker("paced"):
            item.add_marker(pytest.mark.xdist_group(PACED_GROUP))
        elif _module_scoped(item):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    items.sort(key=_rank)


@pytest.fixture(autouse=True)
def no_leaks():
    """Fail a test that leaves a thread, a child process, a socket or a pty behind."""
    threads, children, fds = set(threading.enumerate()), _children(), _fds()
    yield
    deadline = time.monotonic() + GRACE_S
    left = _leaks(threads, children, fds)
    while left and time.monotonic() < deadline:
        gc.collect()
        time.sleep(0.05)
        left = _leaks(threads, children, fds)
    assert not left, f"outlived the test: {left}"


@pytest.fixture
def wall_clock() -> WallClock:
    """A clock that runs at speed 1.0."""
    return WallClock()
