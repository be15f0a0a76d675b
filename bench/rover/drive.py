"""Drive and slip model of the bench, and the wheel-encoder sensor.

Slip model: the commanded speed v_cmd sets the commanded wheel rate omega = v_cmd / r. The motor
shafts (and so the encoders) turn at omega: encoder counts integrate omega, whatever the slip.
A prescribed slip profile s(t) (piecewise-linear table of (t_s, s)) says how much of that
rolling the body must lose: the physics wheel joints (the wheel-soil contact) are driven at the
rate that advances the body at (1 - s) v_cmd, corrected by a proportional servo on the measured
body progress (the rover frame origin's travel along the rover's Y axis) against the target
integral of (1 - s) v_cmd. The true slip ratio s = 1 - v_body / (omega r) therefore follows the
profile: with s = 0 the body advances as far as the wheels roll, with s = 1 it stands still
while the encoders keep counting.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.rover.dims import WHEEL_NAMES, WHEEL_RADIUS_M
from bench.rover.interp import interp_one
from estimator.errors import ConfigError
from estimator.protocols.samples import WheelSample
from estimator.validation import BadValueError, Validated, check_number, check_numbers, custom, show

if TYPE_CHECKING:
    from bench.world import World  # the world imports its sensors and devices


def _slip_points(value: Any) -> tuple[tuple[float, float], ...]:
    """A non-empty table of (t_s, s): times increasing strictly, slip ratios in 0..1."""
    if isinstance(value, str) or not isinstance(value, list | tuple | np.ndarray) or not len(value):
        raise BadValueError(f"{show(value)} is not allowed; allowed: a non-empty table of (t_s, s)")
    pts = []
    for i, pt in enumerate(value):
        try:
            t, s = check_numbers(pt, 2)
            pts.append((t, check_number(s, 0.0, 1.0)))
        except BadValueError as exc:
            raise BadValueError(f"point {i} {show(pt)}: {exc}") from None
    if any(b[0] <= a[0] for a, b in itertools.pairwise(pts)):
        raise BadValueError(f"times {[t for t, _ in pts]} are not allowed; allowed: times that increase "
                            "strictly")
    return tuple(pts)


@dataclass(frozen=True)
class SlipProfile(Validated):
    """Piecewise-linear slip ratio s(t) from a table of (t_s, s); constant beyond its ends."""

    points: tuple[tuple[float, float], ...] = custom(((0.0, 0.0),), _slip_points, schema={
        "type": "array", "minItems": 1,
        "items": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}},
        doc="(t_s, s) pairs, the times increasing strictly, 0 <= s <= 1")

    @cached_property
    def _table(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The times and the slip ratios, apart (made once: the drive asks at every truth tick)."""
        ts, ss = zip(*self.points, strict=True)
        return ts, ss

    def at(self, t_s: np.ndarray | float) -> np.ndarray | np.float64:
        """Slip ratio at time(s) ``t_s``."""
        ts, ss = self._table
        if isinstance(t_s, float | int):
            return np.float64(interp_one(float(t_s), ts, ss))
        return np.interp(t_s, ts, ss)

    def mean_advance(self, t0_s: float, t1_s: float, n: int = 64) -> float:
        """Mean of (1 - s) over t0..t1 (trapezoidal)."""
        if n == 3 and t1_s > t0_s:  # the drive's call, in floats: numpy's linspace and mean, bit for bit
            ts, ss = self._table
            a, b, c = (1.0 - interp_one(t, ts, ss) for t in (t0_s, (t1_s - t0_s) / 2 + t0_s, t1_s))
            return ((a + b) + c) / 3
        t = np.linspace(t0_s, t1_s, n)
        return float(np.mean(1.0 - self.at(t))) if t1_s > t0_s else float(1.0 - self.at(t0_s))


class DriveController:
    """Commanded speed, encoder shaft angle, and the slip servo on the physics wheel rate."""

    def __init__(self, speed_m_s: float, slip: SlipProfile, gain_per_s: float = 2.0) -> None:
        if not 0.0 <= speed_m_s <= 0.2:
            raise ConfigError(f"DriveController: speed_m_s={speed_m_s!r} must be in 0..0.2")
        self.speed_m_s = float(speed_m_s)
        self.slip = slip
        self.gain_per_s = gain_per_s
        self.t_s = 0.0
        self.commanded_travel_m = 0.0
        self.target_travel_m = 0.0
        self.soil_slip = 0.0
        """The soil's slip where the wheels are now (bench.world_faults: soft soil), composed with the
        profile's: the body advances by (1 - s_profile) (1 - s_soil) of the rolling."""

    def shaft_angle(self, t_s: float) -> float:
        """Shaft rotation (rad) at ``t_s`` >= the last update (integral of the commanded rate)."""
        return (self.commanded_travel_m + self.speed_m_s * (t_s - self.t_s)) / WHEEL_RADIUS_M

    def update(self, t_s: float, travel_m: float) -> float:
        """Advance the integrals to ``t_s``; return the physics wheel rate for the measured travel."""
        dt = t_s - self.t_s
        soil = 1.0 - self.soil_slip
        if dt > 0:
            self.target_travel_m += self.speed_m_s * dt * self.slip.mean_advance(self.t_s, t_s, n=3) * soil
            self.commanded_travel_m += self.speed_m_s * dt
            self.t_s = t_s
        v = self.speed_m_s * (1.0 - float(self.slip.at(t_s))) * soil
        v += self.gain_per_s * (self.target_travel_m - travel_m)
        return max(v, 0.0) / WHEEL_RADIUS_M

    def imposed_slip(self, t_s: float) -> float:
        """The slip the bench imposes at t_s: the profile's, composed with the soil's (if any)."""
        profile = float(self.slip.at(t_s))
        return profile if self.soil_slip == 0.0 else 1.0 - (1.0 - profile) * (1.0 - self.soil_slip)


class WheelEncoders:
    """Built-in sensor: integer encoder counts of the fitted wheels at a fixed rate."""

    def __init__(self, drive: DriveController, wheels: tuple[str, ...], rate_hz: float = 50.0,
                 counts_per_rev: int = 4096) -> None:
        if isinstance(counts_per_rev, bool) or not isinstance(counts_per_rev, int) or counts_per_rev <= 0:
            raise ConfigError(f"WheelEncoders: counts_per_rev={counts_per_rev!r} must be a positive integer")
        if not 0 < rate_hz <= 1000:
            raise ConfigError(f"WheelEncoders: rate_hz={rate_hz!r} must be in (0, 1000]")
        self.drive = drive
        self.fitted = tuple(w in wheels for w in WHEEL_NAMES)
        self.period_s = 1.0 / rate_hz
        self.counts_per_rev = counts_per_rev
        self._next = 0
        self._held_rad = [0.0] * len(WHEEL_NAMES)
        """Rotation each wheel's shaft has not made while held (a stalled wheel: bench.world_faults)."""
        self._frozen_rad: list[float | None] = [None] * len(WHEEL_NAMES)

    def shaft_counts(self, t_s: float) -> int:
        """Counts of the commanded rolling at ``t_s`` (a wheel never held)."""
        return int(np.floor(self.drive.shaft_angle(t_s) / (2 * np.pi) * self.counts_per_rev))

    def counts_at(self, t_s: float) -> tuple[int | None, ...]:
        """Counts of each wheel (None if missing) at ``t_s``."""
        if not any(self._held_rad) and all(f is None for f in self._frozen_rad):
            count = self.shaft_counts(t_s)
            return tuple(count if fitted else None for fitted in self.fitted)
        return tuple(int(np.floor(self._angle(i, t_s) / (2 * np.pi) * self.counts_per_rev)) if fitted
                     else None for i, fitted in enumerate(self.fitted))

    def _angle(self, wheel: int, t_s: float) -> float:
        frozen = self._frozen_rad[wheel]
        return frozen if frozen is not None else self.drive.shaft_angle(t_s) - self._held_rad[wheel]

    def hold(self, wheel: int, t_s: float) -> None:
        """The wheel's shaft stops turning at t_s: its counts stay where they are until released."""
        if self._frozen_rad[wheel] is None:
            self._frozen_rad[wheel] = self._angle(wheel, t_s)

    def release(self, wheel: int, t_s: float) -> None:
        """The wheel turns again from t_s (its counts go on from where they stopped)."""
        frozen = self._frozen_rad[wheel]
        if frozen is not None:
            self._held_rad[wheel] = self.drive.shaft_angle(t_s) - frozen
            self._frozen_rad[wheel] = None

    def update(self, world: World, t_prev_s: float, t_now_s: float) -> list[WheelSample]:
        """Samples for the ticks up to ``t_now_s`` not yet reported."""
        out = []
        while self._next * self.period_s <= t_now_s + 1e-9:
            t = self._next * self.period_s
            out.append(WheelSample(t_s=t, counts=self.counts_at(t)))
            self._next += 1
        return out
