"""A device's periodic output in device time: started and stopped by command, each cycle due at its own time.

The device samples on its own clock, free-running from power-on (device time 0): a start at t_start
begins with the clock's next cycle t0 (the first multiple of ``period_s`` at or after it), so the
cycles' device times are those of the clock whenever the start command came (a HIL run's samples are a
direct run's, docs/scenarios.md). Cycle n is due at exactly ``t0 + n * period_s`` (no accumulated
rounding), whenever the
device is ticked: a late tick gives every cycle it passed, each with its own time, never one re-timed to
the tick. ``late`` tells whether a cycle leaves a full period or more after its time (the emulator
could not keep up: it is counted, not hidden).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

from firmware_sim.faults import CanFaults, CanFaultState

_EPS_S = 1e-9
_EPS_CYCLES = 1e-6
"""A start within a millionth of a period after a cycle's time is taken as at that cycle."""


class PeriodicOutput:
    """The AMU's output cycle, shared by its CAN frames and its text line: start, stop, the cycles due."""

    def __init__(self, period_s: float, faults: CanFaults | None = None) -> None:
        self.period_s = period_s
        self.faults = CanFaultState(faults or CanFaults())
        self.running = False
        self._t0_s = 0.0
        self._n = 0
        self.cycles_late = 0
        """Cycles that left a full period or more after their own device time."""
        self.max_late_s = 0.0

    def start(self, now_s: float) -> None:
        """Start with the device clock's next cycle at or after now_s (a start while running changes
        nothing)."""
        if not self.running:
            t0 = math.ceil(now_s / self.period_s - _EPS_CYCLES) * self.period_s
            self.running, self._t0_s, self._n = True, t0, 0

    def stop(self) -> None:
        """Stop sending."""
        self.running = False

    def next_due_s(self) -> float | None:
        """Device time of the next cycle, or None while stopped."""
        return self._t0_s + self._n * self.period_s if self.running else None

    def take(self, now_s: float) -> float | None:
        """The next cycle's time if it is due by now_s (it is then passed), else None."""
        t = self.next_due_s()
        if t is None or t > now_s + _EPS_S:
            return None
        self._n += 1
        return t

    def lost(self, t_s: float) -> bool:
        """True when the configured CanFaults lose the cycle of t_s (a random drop, a silence)."""
        return self.faults.lose(t_s)

    def late(self, t_s: float, now_s: float) -> bool:
        """Note how late the cycle of t_s leaves at now_s; True (and counted) from a full period on."""
        lateness = now_s - t_s
        self.max_late_s = max(self.max_late_s, lateness)
        if lateness >= self.period_s - _EPS_S:
            self.cycles_late += 1
            return True
        return False

    def due(self, now_s: float) -> Iterator[float]:
        """The cycle times due up to now_s, each once, without those the CanFaults lose."""
        while (t := self.take(now_s)) is not None:
            self.late(t, now_s)
            if not self.lost(t):
                yield t
