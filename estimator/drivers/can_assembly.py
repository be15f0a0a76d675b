"""Pieces of the CAN driver: the bus device clock, the AMU cycle assembler and the wheel set assembler."""

from __future__ import annotations

import math
from dataclasses import dataclass

from estimator.drivers.device_time import CounterUnwrapper
from estimator.protocols.amu import AmuAccel, AmuAngles, AmuRates, attitude_sample
from estimator.protocols.samples import AttitudeSample, WheelSample


@dataclass
class CanDevicesStats:
    """What the CAN driver passed on and dropped (counters only grow)."""

    frames: int = 0
    attitude_samples: int = 0
    tilt_samples: int = 0
    wheel_samples: int = 0
    incomplete_amu: int = 0
    """AMU cycles dropped because 0x041/0x042/0x043 did not arrive in order."""
    incomplete_wheel_sets: int = 0
    """Wheel samples passed on with None for a wheel that did not report."""
    bad_frames: int = 0
    """Frames of known IDs with a bad length or field."""
    unknown_ids: int = 0
    amu_before_bus_time: int = 0
    """AMU cycles stamped before any motor status gave the bus time (counted from 0)."""
    amu_after_reopen: int = 0
    """AMU cycles dropped after the bus was reopened, before a new motor status gave the bus time again (the
    time before the gap would stamp them)."""


class BusClock:
    """Device time of the bus: the latest motor status time, one unwrapper per sending driver."""

    def __init__(self) -> None:
        self._unwrappers: dict[int, CounterUnwrapper] = {}
        self.latest_s: float | None = None
        self.generation = 0
        """Grows each time the bus time advances (a new round of statuses)."""

    def status_time_s(self, arbitration_id: int, t_ms: int) -> float:
        """Unwrapped time of one driver's status; advances the bus time when it is newer."""
        unwrapper = self._unwrappers.setdefault(arbitration_id, CounterUnwrapper(24))
        t_s = unwrapper.update_s(t_ms)
        if self.latest_s is None or t_s > self.latest_s + 1e-9:
            self.latest_s = t_s
            self.generation += 1
        return t_s


class AmuAssembler:
    """Collects one 0x041, 0x042, 0x043 cycle in that order and stamps it from the bus clock."""

    def __init__(self, clock: BusClock, stats: CanDevicesStats, period_s: float = 0.02) -> None:
        self.clock = clock
        self.stats = stats
        self.period_s = period_s
        self._angles: AmuAngles | None = None
        self._rates: AmuRates | None = None
        self._generation = -1
        self._since_status = 0
        self._last_s = -math.inf
        self._held: int | None = None

    def hold(self) -> None:
        """The bus was reopened: drop the cycles until a new motor status advances the bus time."""
        self._held = self.clock.generation

    def add(self, message: AmuAngles | AmuRates | AmuAccel) -> AttitudeSample | None:
        """The sample completed by ``message``, or None; out-of-order cycles are counted and dropped."""
        if isinstance(message, AmuAngles):
            if self._angles is not None:
                self.stats.incomplete_amu += 1
            self._angles, self._rates = message, None
            return None
        if isinstance(message, AmuRates):
            if self._angles is None or self._rates is not None:
                self._drop()
            else:
                self._rates = message
            return None
        if self._angles is None or self._rates is None:
            self._drop()
            return None
        angles, rates = self._angles, self._rates
        self._angles = self._rates = None
        if self._held is not None and self._held == self.clock.generation:
            self.stats.amu_after_reopen += 1
            return None
        self._held = None
        return attitude_sample(angles, self._stamp(), rates)

    def _drop(self) -> None:
        self.stats.incomplete_amu += 1
        self._angles = self._rates = None

    def _stamp(self) -> float:
        if self.clock.generation != self._generation:
            self._generation, self._since_status = self.clock.generation, 0
        if self.clock.latest_s is None:
            self.stats.amu_before_bus_time += 1
        base = self.clock.latest_s if self.clock.latest_s is not None else 0.0
        t_s = base + self.period_s * self._since_status
        self._since_status += 1
        if t_s <= self._last_s + 1e-9:  # a status (whole ms) no later than the cycle before: one period on
            t_s = self._last_s + self.period_s
        self._last_s = t_s
        return round(t_s, 6)


class WheelAssembler:
    """Groups the wheel statuses of one device time into a WheelSample (None for a wheel that is missing)."""

    def __init__(self, present: tuple[int, ...], stats: CanDevicesStats, n_wheels: int = 4) -> None:
        self.present = frozenset(present)
        self.stats = stats
        self.n_wheels = n_wheels
        self._t_s: float | None = None
        self._counts: dict[int, int] = {}

    def add(self, wheel: int, counts: int, t_s: float) -> list[WheelSample]:
        """Samples completed by one wheel status (an older incomplete set is flushed first)."""
        if wheel not in self.present:
            return []
        out = []
        if self._t_s is not None and abs(t_s - self._t_s) > 1e-9:
            out.append(self._flush())
        self._t_s = t_s
        self._counts[wheel] = counts
        if self.present <= self._counts.keys():
            out.append(self._flush())
        return out

    def _flush(self) -> WheelSample:
        assert self._t_s is not None
        if not self.present <= self._counts.keys():
            self.stats.incomplete_wheel_sets += 1
        sample = WheelSample(t_s=self._t_s, counts=tuple(self._counts.get(i) for i in range(self.n_wheels)))
        self._t_s, self._counts = None, {}
        return sample
