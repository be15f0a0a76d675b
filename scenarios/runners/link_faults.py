"""Link faults of a run's fault plan, applied where the bench sits on the path (scenarios.runners.link).

With link faults the onboard's downlink goes to the run's recorder alone, which relays each datagram
to the ground tools: a ``link.drop`` loses a datagram before the recorder and the ground tools see it,
a ``link.reorder`` holds one back behind the next (both at the fault's rate, drawn per datagram from
its arrival number), and a ``link.uplink_delay`` holds every ground command that reaches the run's
command relay for ``delay_s`` before passing it on. The plan's times are simulated seconds (asked at
the simulated time a datagram or command arrives); a delay is simulated seconds too, so at speed X it
lasts ``delay_s / X`` of wall time. What each fault did is counted on the plan (``datagrams_dropped``,
``datagrams_reordered``, ``commands_delayed``).
"""

from __future__ import annotations

import heapq
import itertools
import logging
import threading
import time
from collections.abc import Callable

from firmware_sim.fault_plan import FaultPlan

log = logging.getLogger(__name__)
TARGET = "link"
DOWNLINK_KINDS = ("drop", "reorder")


def has_link_faults(plan: FaultPlan | None) -> bool:
    """Whether a plan holds any link fault (scheduled or placed)."""
    if plan is None:
        return False
    events = [*plan.pending, *(f.event for f in plan.faults)]
    return any(ev.target == TARGET for ev in events)


class LinkFaults:
    """The downlink's drops and reorders and the uplink's delay, asked per datagram and per command."""

    def __init__(self, plan: FaultPlan, sim_time: Callable[[], float], speed: float = 1.0) -> None:
        self.plan = plan
        self.sim_time = sim_time
        self.speed = float(speed)
        self.arrived = 0
        """Downlink datagrams that reached the relay (each one's number is its draw's key)."""
        self._held: list[bytes] = []
        self._lock = threading.Lock()

    def downlink(self, data: bytes) -> list[bytes]:
        """The datagrams to pass on now for one arrival: none (dropped or held), it, or it and the held."""
        with self._lock:
            n = self.arrived
            self.arrived += 1
            t = self.sim_time()
            drop = self.plan.active_at(TARGET, "drop", t)
            if drop is not None and self.plan.hit(drop, n):
                self.plan.count(drop, "datagrams_dropped")
                return []
            held, self._held = self._held, []
            reorder = self.plan.active_at(TARGET, "reorder", t)
            if not held and reorder is not None and self.plan.hit(reorder, n):
                self.plan.count(reorder, "datagrams_reordered")
                self._held = [data]
                return []
            return [data, *held]

    def flush(self) -> list[bytes]:
        """The datagram still held back (the link closes: it goes on late rather than never)."""
        with self._lock:
            held, self._held = self._held, []
            return held

    def uplink_delay_wall_s(self) -> float:
        """Wall seconds to hold a command arriving now (0: pass it on at once); counted."""
        fault = self.plan.active_at(TARGET, "uplink_delay", self.sim_time())
        if fault is None or not fault.event.delay_s:
            return 0.0
        self.plan.count(fault, "commands_delayed")
        return fault.event.delay_s / self.speed


class DelayLine:
    """One thread that calls each queued action at its due wall time (monotonic), in order."""

    def __init__(self, name: str = "run-link-delay", clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._queue: list[tuple[float, int, Callable[[], None]]] = []
        self._order = itertools.count()
        self._cond = threading.Condition()
        self._closed = False
        self.dropped_at_close = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, delay_s: float, action: Callable[[], None]) -> None:
        """Call action delay_s from now."""
        with self._cond:
            heapq.heappush(self._queue, (self.clock() + delay_s, next(self._order), action))
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._closed and (not self._queue or self._queue[0][0] > self.clock()):
                    wait = self._queue[0][0] - self.clock() if self._queue else None
                    self._cond.wait(wait)
                if self._closed:
                    return
                _, _, action = heapq.heappop(self._queue)
            try:
                action()
            except OSError as exc:
                log.warning("delayed command: %s", exc)

    def close(self) -> None:
        """Stop; actions not yet due are dropped (counted in ``dropped_at_close``)."""
        with self._cond:
            self._closed = True
            self.dropped_at_close = len(self._queue)
            self._queue.clear()
            self._cond.notify()
        self._thread.join()
