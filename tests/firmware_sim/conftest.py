"""Fixtures of the emulator tests: a leak check on threads and fds, scripted devices on real ports."""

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
    """Fail a test that leaves a thread or an open fd behind."""
    threads_before = set(threading.enumerate())
    fds_before = _fds()
    yield
    threads = _settle(lambda: [t for t in threading.enumerate() if t not in threads_before and t.is_alive()])
    assert not threads, f"threads outlived the test: {[t.name for t in threads]}"
    fds = _settle(lambda: sorted(_fds() - fds_before))
    details = {fd: os.readlink(f"/proc/self/fd/{fd}") for fd in fds if os.path.exists(f"/proc/self/fd/{fd}")}
    assert not fds, f"fds outlived the test: {details}"


class WallClock:
    """Simulated time = wall time since creation (tests only: the bench owns the real clock)."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self._start = time.monotonic() - t0_s

    def __call__(self) -> float:
        return time.monotonic() - self._start


@pytest.fixture
def wall_clock() -> WallClock:
    """A clock that runs at speed 1.0."""
    return WallClock()
