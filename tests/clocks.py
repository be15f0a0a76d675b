"""Clocks for tests that pace emulated devices against the wall (the bench owns the real clock)."""

from __future__ import annotations

import time


class WallClock:
    """Simulated time = wall time since creation plus t0 (tests only: the bench owns the real clock)."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self._start = time.monotonic() - t0_s

    def __call__(self) -> float:
        return time.monotonic() - self._start
