"""Helpers of the driver tests (the leak check is tests/conftest.py's, on every test)."""

from __future__ import annotations

import time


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
