"""Device backends: where the emulators get their data (the bench implements them; scripted ones here)."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from estimator.protocols.samples import (
    LRF_FRONT_STEP,
    LRF_NO_ECHO_MM,
    LRF_ROTATION_S,
    LRF_STEP_RAD,
    LRF_STEPS,
    AttitudeSample,
    ScanLine,
)
from estimator.validation import Validated, integer, number

Clock = Callable[[], float]
"""Simulated time in seconds."""
_HISTORY = 256
"""Commands a scripted motor remembers (its recent past: a status measured at its own, earlier time)."""


class LrfBackend(Protocol):
    """The LRF model: scan lines of 761 steps, one every 50 ms of simulated time."""

    def now_s(self) -> float:
        """Simulated time."""

    def latest_scan(self) -> ScanLine | None:
        """The newest complete scan line, or None before the first."""

    def scans_after(self, t_s: float) -> Sequence[ScanLine]:
        """Complete scan lines with a time later than t_s, oldest first."""


class AmuBackend(Protocol):
    """The attitude truth with the configured sensor error already applied."""

    def now_s(self) -> float:
        """Simulated time."""

    def attitude_at(self, t_s: float) -> AttitudeSample:
        """Attitude the sensor reports for time t_s."""


class TiltBackend(Protocol):
    """The tilt motor of the LRF (one that also has ``angle_deg_at(t_s)``, the angle at a recent time,
    gives each status the angle of its own device time: firmware_sim/can/motors.py)."""

    def command(self, target_deg: float, rate_deg_s: float) -> None:
        """Move towards target_deg at rate_deg_s."""

    def angle_deg(self) -> float:
        """Measured tilt angle (from the downward vertical)."""


class WheelBackend(Protocol):
    """The four wheel motors (0 front-left, 1 front-right, 2 rear-left, 3 rear-right); one that also has
    ``encoder_counts_at(wheel, t_s)`` gives each status the count of its own device time."""

    def set_speed(self, wheel: int, m_s: float) -> None:
        """Commanded rim speed of one wheel."""

    def encoder_counts(self, wheel: int) -> int:
        """Encoder counter of one wheel."""


class ManualClock:
    """A simulated clock that only moves when told to (for tests and scripted runs)."""

    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = float(t_s)

    def __call__(self) -> float:
        """Current simulated time."""
        return self.t_s

    def advance(self, dt_s: float) -> float:
        """Move the clock forward; returns the new time."""
        self.t_s += dt_s
        return self.t_s


def flat_floor_ranges_mm(tilt_deg: float, height_m: float = 1.48, l_gap_m: float = 0.1015,
                         dmax_mm: int = 100000) -> np.ndarray:
    """Ranges of the 761 steps to a flat floor for a level rover (conventions.md geometry)."""
    theta = math.radians(tilt_deg)
    psi = (np.arange(LRF_STEPS) - LRF_FRONT_STEP) * LRF_STEP_RAD
    down = np.cos(psi) * math.cos(theta)
    centre_z = height_m - l_gap_m * math.cos(theta)
    with np.errstate(divide="ignore"):
        r_mm = np.where(down > 1e-9, 1000.0 * centre_z / np.maximum(down, 1e-9), np.inf)
    out = np.rint(np.where(r_mm <= dmax_mm, r_mm, LRF_NO_ECHO_MM)).astype(np.int64)
    return out


@dataclass(frozen=True)
class ScriptedLrfConfig(Validated):
    """A scripted LRF: flat floor seen at a fixed tilt, optional seeded range noise."""

    tilt_deg: float = number(45.0, 0.0, 180.0, lo_open=True, hi_open=True)
    noise_mm: float = number(0.0, 0.0, None)
    seed: int = integer(0)
    t0_s: float = number(0.0)
    history: int = integer(64, 1, doc="scan lines kept")


class ScriptedLrf:
    """LRF backend: line k has t_s = t0 + 0.05 k and is complete 50 ms later; same line, same ranges."""

    def __init__(self, clock: Clock, config: ScriptedLrfConfig | None = None) -> None:
        self.clock = clock
        self.config = config or ScriptedLrfConfig()
        self._floor = flat_floor_ranges_mm(self.config.tilt_deg)

    def now_s(self) -> float:
        """Simulated time."""
        return self.clock()

    def line(self, k: int) -> ScanLine:
        """Scan line number k (deterministic)."""
        ranges = self._floor.copy()
        if self.config.noise_mm > 0:
            rng = np.random.default_rng([self.config.seed, k])
            noise = np.rint(rng.normal(0.0, self.config.noise_mm, LRF_STEPS)).astype(np.int64)
            ranges = np.where(ranges > LRF_NO_ECHO_MM, np.maximum(ranges + noise, 100), ranges)
        return ScanLine(t_s=self.config.t0_s + k * LRF_ROTATION_S, ranges_mm=ranges)

    def _last_complete(self) -> int:
        return math.floor((self.clock() - self.config.t0_s) / LRF_ROTATION_S + 1e-9) - 1

    def latest_scan(self) -> ScanLine | None:
        """Newest complete line."""
        k = self._last_complete()
        return self.line(k) if k >= 0 else None

    def scans_after(self, t_s: float) -> list[ScanLine]:
        """Complete lines newer than t_s (at most ``history``)."""
        last = self._last_complete()
        first = max(0, last - self.config.history + 1)
        if math.isfinite(t_s):
            first = max(first, math.floor((t_s - self.config.t0_s) / LRF_ROTATION_S + 1e-9) + 1)
        return [self.line(k) for k in range(first, last + 1)]

    def line_at(self, t_s: float) -> ScanLine:
        """The line whose step 0 was measured at t_s (nearest)."""
        return self.line(round((t_s - self.config.t0_s) / LRF_ROTATION_S))


class ConstantAmu:
    """AMU backend reporting the same attitude at every time."""

    def __init__(self, clock: Clock, roll_rad: float = 0.0, pitch_rad: float = 0.0, yaw_rad: float = 0.0,
                 rates: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.clock = clock
        self.angles = (roll_rad, pitch_rad, yaw_rad)
        self.rates = rates

    def now_s(self) -> float:
        """Simulated time."""
        return self.clock()

    def attitude_at(self, t_s: float) -> AttitudeSample:
        """The constant attitude stamped t_s."""
        return AttitudeSample(t_s, *self.angles, *self.rates)


class IdealTilt:
    """Tilt backend that moves at exactly the commanded rate in simulated time (it knows its recent past)."""

    def __init__(self, clock: Clock, angle_deg: float = 90.0) -> None:
        self.clock = clock
        self._moves: deque[tuple[float, float, float, float]] = deque(maxlen=_HISTORY)
        """(time, angle then, target, rate) at each command, oldest first."""
        self._moves.append((clock(), float(angle_deg), float(angle_deg), 0.0))

    def command(self, target_deg: float, rate_deg_s: float) -> None:
        """Move towards target_deg at rate_deg_s."""
        now = self.clock()
        self._moves.append((now, self.angle_deg_at(now), float(target_deg), abs(float(rate_deg_s))))

    def angle_deg(self) -> float:
        """Current angle."""
        return self.angle_deg_at(self.clock())

    def angle_deg_at(self, t_s: float) -> float:
        """The angle at t_s (from the last command before it; the oldest known angle before that)."""
        t0, angle, target, rate = next((m for m in reversed(self._moves) if m[0] <= t_s), self._moves[0])
        step = rate * max(0.0, t_s - t0)
        delta = target - angle
        return target if abs(delta) <= step else angle + math.copysign(step, delta)


class IdealWheels:
    """Wheel backend: encoders integrate the commanded speed exactly (no slip); it knows its recent past."""

    def __init__(self, clock: Clock, counts_per_m: float = 10000.0, n_wheels: int = 4) -> None:
        self.clock = clock
        self.counts_per_m = counts_per_m
        self._speed = [0.0] * n_wheels
        self._changes: list[deque[tuple[float, float, float]]] = [
            deque([(clock(), 0.0, 0.0)], maxlen=_HISTORY) for _ in range(n_wheels)]
        """Per wheel: (time, distance then, speed from then) at each speed change, oldest first."""

    def set_speed(self, wheel: int, m_s: float) -> None:
        """Commanded rim speed of one wheel."""
        now = self.clock()
        self._changes[wheel].append((now, self._distance(wheel, now), float(m_s)))
        self._speed[wheel] = float(m_s)

    def speed(self, wheel: int) -> float:
        """Last commanded speed of one wheel."""
        return self._speed[wheel]

    def _distance(self, wheel: int, t_s: float) -> float:
        changes = self._changes[wheel]
        t0, dist, speed = next((c for c in reversed(changes) if c[0] <= t_s), changes[0])
        return dist + speed * max(0.0, t_s - t0)

    def encoder_counts(self, wheel: int) -> int:
        """Counts of one wheel now."""
        return self.encoder_counts_at(wheel, self.clock())

    def encoder_counts_at(self, wheel: int, t_s: float) -> int:
        """Counts of one wheel at t_s (a recent time)."""
        return math.floor(self._distance(wheel, t_s) * self.counts_per_m)
