"""A device's periodic output in device time: started and stopped by command, each sample due once."""

from __future__ import annotations

from collections.abc import Iterator

from firmware_sim.faults import CanFaults, CanFaultState


class PeriodicOutput:
    """The AMU's output cycle, shared by its CAN frames and its text line: start, stop, the samples due."""

    def __init__(self, period_s: float, faults: CanFaults | None = None) -> None:
        self.period_s = period_s
        self.faults = CanFaultState(faults or CanFaults())
        self.running = False
        self._next_s = 0.0

    def start(self, now_s: float) -> None:
        """Start at now_s (a start while running changes nothing)."""
        if not self.running:
            self.running, self._next_s = True, now_s

    def stop(self) -> None:
        """Stop sending."""
        self.running = False

    def due(self, now_s: float) -> Iterator[float]:
        """The sample times due up to now_s, each once, without those the faults lose."""
        while self.running and self._next_s <= now_s + 1e-9:
            t = self._next_s
            self._next_s += self.period_s
            if not self.faults.lose(t):
                yield t
