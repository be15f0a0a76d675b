"""Shared fixtures of the driver tests: a leak check on threads and fds, and a wall-paced clock."""

from __future__ import annotations

import gc
import os
import threading
import time

import pytest


def _fds() -> set[int]:
    return {int(n) for n in os.listdir("/proc/self/fd")}


def _settle(check, timeout_s: float = 2.0):
    deadline = time.monotonic() + timeout_s
    while True:
        gc.collect()
        result = check()
        if not result or time.monotonic() > deadline:
            return result
        time.sleep(0.02)


@pytest.fixture(autouse=True)
def no_leaks():
    """Fail a test that leaves a thread or an open fd (port, socket, pty) behind."""
    threads_before = set(threading.enumerate())
    fds_before = _fds()
    yield
    threads = _settle(lambda: [t for t in threading.enumerate() if t not in threads_before and t.is_alive()])
    assert not threads, f"threads outlived the test: {[t.name for t in threads]}"
    fds = _settle(lambda: sorted(_fds() - fds_before))
    details = {fd: os.readlink(f"/proc/self/fd/{fd}") for fd in fds if os.path.exists(f"/proc/self/fd/{fd}")}
    assert not fds, f"fds outlived the test: {details}"


class WallClock:
    """Simulated time = wall time since creation plus t0 (tests only: the bench owns the real clock)."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self._start = time.monotonic() - t0_s

    def __call__(self) -> float:
        return time.monotonic() - self._start


class FakeMonotonic:
    """A watchdog clock the test moves by hand."""

    def __init__(self) -> None:
        self.t_s = 0.0

    def __call__(self) -> float:
        return self.t_s


def poll_until(driver, n_lines: int, max_polls: int = 400, wait_s: float = 0.01) -> list:
    """Poll a driver until it gave n_lines lines (bounded)."""
    got: list = []
    for _ in range(max_polls):
        got += driver.poll()
        if len(got) >= n_lines:
            return got
        time.sleep(wait_s)
    raise AssertionError(f"only {len(got)} of {n_lines} lines after {max_polls} polls: {driver.stats}")
