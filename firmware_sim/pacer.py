"""A thread that ticks the devices from an injected clock (the bench's paced simulated clock)."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from estimator.errors import ConfigError

log = logging.getLogger(__name__)


class Pacer:
    """Calls ``tick(clock())`` every ``period_s`` (wall waiting) until stopped; the clock decides the time."""

    def __init__(self, tick: Callable[[float], None], clock: Callable[[], float], period_s: float = 0.005,
                 name: str = "firmware_sim-pacer") -> None:
        if not period_s > 0:
            raise ConfigError(f"Pacer.period_s={period_s!r}: must be > 0")
        self._tick = tick
        self._clock = clock
        self._period = period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.errors = 0

    def start(self) -> Pacer:
        """Start ticking."""
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(self._period):
            try:
                self._tick(self._clock())
            except Exception:
                self.errors += 1
                log.exception("device tick failed")

    def stop(self) -> None:
        """Stop and join."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
