"""The onboard's heartbeat: a ``status`` packet every second of the onboard's monotonic clock, from a thread
of its own, so that the ground hears the rover in every phase (the standing sweep, the reference map's
build that holds the main loop for seconds, a load that slows it) and a ground tool's STALE means the
rover went quiet. The values are plain attributes the main loop keeps (no counter is read across threads).
"""

from __future__ import annotations

import logging
import math
import secrets
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

log = logging.getLogger("rover-onboard.ground")

HEARTBEAT_S = 1.0
"""Period of the status packet (onboard monotonic seconds)."""


def new_boot_id() -> int:
    """A random boot id (1..2**32-1) for this start of the program."""
    return 1 + secrets.randbelow(0xFFFFFFFE)


class Heartbeat:
    """Calls ``send(t_s, values)`` every ``period_s`` until ``stop``; ``values()`` gives (t_s, fields)."""

    def __init__(self, values: Callable[[], tuple[float, Mapping[str, Any]]],
                 send: Callable[[float, Mapping[str, Any]], object], period_s: float = HEARTBEAT_S,
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self.values, self.send, self.period_s, self.monotonic = values, send, period_s, monotonic
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="onboard-heartbeat", daemon=True)

    def start(self) -> None:
        """Send the first status now, then one a period."""
        self._thread.start()

    def beat(self) -> None:
        """One status packet now."""
        t_s, values = self.values()
        self.send(t_s if math.isfinite(t_s) else 0.0, values)
        self.sent += 1

    def _run(self) -> None:
        next_s = self.monotonic()
        while not self._stop.is_set():
            try:
                self.beat()
            except Exception:                       # the heartbeat never takes the rover down
                log.exception("status packet not sent")
            next_s += self.period_s
            now = self.monotonic()
            if next_s < now:                        # the host stalled: the next one now, not a burst
                next_s = now
            self._stop.wait(next_s - now)

    def stop(self) -> None:
        """Stop the thread (and wait for it)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
