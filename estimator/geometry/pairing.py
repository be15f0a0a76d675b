"""Pairing each scan line with the attitude and tilt at its own device time.

Bounded time-series buffers interpolate linearly between samples (angles the short way round)
and answer "not yet" (None) for times after the newest sample (before the first by more than a small
tolerance): they never extrapolate, and what they answer does not depend on when a sample arrives.
Step k of a line is measured at ``t_line + k * LRF_STEP_S`` (docs/conventions.md: ``t_line`` is the time
of step 0).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from itertools import pairwise
from typing import overload

import numpy as np

from estimator.errors import ConfigError
from estimator.geometry.frames import unwrap_angles, wrap_angle
from estimator.protocols.samples import LRF_STEP_S, AttitudeSample, ScanLine, TiltSample

DEFAULT_TOLERANCE_S = 0.002
"""How far past the buffered data a query may reach (the end value is then held)."""


class TimeSeries:
    """Bounded, time-sorted buffer of fixed-width sample rows; some columns are angles that wrap."""

    def __init__(self, width: int, angular: tuple[bool, ...], max_samples: int = 4096,
                 tolerance_s: float = DEFAULT_TOLERANCE_S) -> None:
        if max_samples < 2:
            raise ConfigError(f"TimeSeries max_samples={max_samples}: must be at least 2")
        if not tolerance_s >= 0.0:
            raise ConfigError(f"TimeSeries tolerance_s={tolerance_s}: must be >= 0 seconds")
        if len(angular) != width:
            raise ConfigError(f"TimeSeries angular={angular}: needs one flag per column ({width})")
        self._t: list[float] = []
        self._v: list[tuple[float, ...]] = []
        self._angular = np.array(angular, dtype=bool)
        self._angular_cols = tuple(bool(a) for a in angular)
        self.max_samples = max_samples
        self.tolerance_s = tolerance_s

    def __len__(self) -> int:
        return len(self._t)

    @property
    def t_first(self) -> float | None:
        """Time of the oldest buffered sample."""
        return self._t[0] if self._t else None

    @property
    def t_last(self) -> float | None:
        """Time of the newest buffered sample."""
        return self._t[-1] if self._t else None

    def append(self, t_s: float, values: tuple[float, ...]) -> None:
        """Add a sample (out-of-order samples are inserted in place; a repeated time replaces)."""
        if not self._t or t_s > self._t[-1]:
            self._t.append(t_s)
            self._v.append(values)
        else:
            i = bisect.bisect_left(self._t, t_s)
            if i < len(self._t) and self._t[i] == t_s:
                self._v[i] = values
            else:
                self._t.insert(i, t_s)
                self._v.insert(i, values)
        if len(self._t) > self.max_samples:
            drop = len(self._t) - self.max_samples
            del self._t[:drop], self._v[:drop]

    def covers(self, t0: float, t1: float | None = None) -> bool:
        """Whether [t0, t1] lies within the buffered data: from the first sample (give or take the
        tolerance) to the newest one. A time past the newest sample waits for the next: a value held there
        would depend on when that sample arrives, and a replay of the run would not give the run's results."""
        t1 = t0 if t1 is None else t1
        if not self._t:
            return False
        return self._t[0] - self.tolerance_s <= t0 and t1 <= self._t[-1]

    def max_step(self, t0: float, t1: float) -> float:
        """The longest interval between the buffered samples that bracket [t0, t1] (0 with fewer than two):
        how far an interpolation over the window reaches across missing data."""
        i = max(bisect.bisect_right(self._t, t0) - 1, 0)
        j = min(bisect.bisect_left(self._t, t1) + 1, len(self._t))
        ts = self._t[i:j]
        return max((b - a for a, b in pairwise(ts)), default=0.0)

    def _slice(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Samples bracketing [t0, t1], angle columns unwrapped."""
        i = max(bisect.bisect_right(self._t, t0) - 1, 0)
        j = min(bisect.bisect_left(self._t, t1) + 1, len(self._t))
        t = np.asarray(self._t[i:j])
        v = np.asarray(self._v[i:j], dtype=float).reshape(len(t), -1)
        if self._angular.any() and len(t) > 1:
            v[:, self._angular] = unwrap_angles(v[:, self._angular].T).T
        return t, v

    def _interp(self, t: np.ndarray, ts: np.ndarray, vs: np.ndarray) -> np.ndarray:
        """Interpolate unwrapped columns at times t (clamped at the ends)."""
        return np.stack([np.interp(t, ts, vs[:, c]) for c in range(vs.shape[1])], axis=-1)

    def at(self, t: float | np.ndarray) -> np.ndarray | None:
        """Values at time(s) t, shape (width,) or (N, width); None when not covered yet."""
        if isinstance(t, float | int):
            return self._at_one(float(t))
        t_arr = np.asarray(t, dtype=float)
        if not self.covers(float(t_arr.min()), float(t_arr.max())):
            return None
        ts, vs = self._slice(float(t_arr.min()), float(t_arr.max()))
        out = self._interp(t_arr, ts, vs)
        out[..., self._angular] = wrap_angle(out[..., self._angular])
        return out

    def _at_one(self, t: float) -> np.ndarray | None:
        """``at`` for one time in scalar arithmetic (the same interpolation, without numpy's overhead)."""
        if not self.covers(t):
            return None
        i = bisect.bisect_right(self._t, t)
        if i <= 0 or i >= len(self._t):
            v = self._v[0] if i <= 0 else self._v[-1]
            return np.array([_wrap(x) if a else x for x, a in zip(v, self._angular_cols, strict=True)])
        t0, t1 = self._t[i - 1], self._t[i]
        f = (t - t0) / (t1 - t0)
        out = []
        for a, b, angular in zip(self._v[i - 1], self._v[i], self._angular_cols, strict=True):
            if angular:
                out.append(_wrap(a + f * _wrap(b - a)))
            else:
                out.append(a + f * (b - a))
        return np.array(out)

    def window(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The piecewise-linear signal over [t0, t1]: knot times and unwrapped values."""
        if t1 < t0 or not self.covers(t0, t1):
            return None
        ts, vs = self._slice(t0, t1)
        inner = (ts > t0) & (ts < t1)
        knots = np.concatenate([[t0], ts[inner], [t1]])
        return knots, self._interp(knots, ts, vs)

    def mean(self, t0: float, t1: float) -> np.ndarray | None:
        """Time average of the interpolated signal over [t0, t1] (its value at t0 if t1 == t0)."""
        win = self.window(t0, t1)
        if win is None:
            return None
        knots, vals = win
        out: np.ndarray = vals[0].copy() if t1 <= t0 else np.trapezoid(vals, knots, axis=0) / (t1 - t0)
        out[self._angular] = wrap_angle(out[self._angular])
        return out

    def spread(self, t0: float, t1: float) -> np.ndarray | None:
        """Max minus min of every column over [t0, t1] (angles unwrapped)."""
        win = self.window(t0, t1)
        return None if win is None else np.ptp(win[1], axis=0)


def _wrap(angle: float) -> float:
    """wrap_angle for one float: [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class Attitude:
    """Roll, pitch, yaw in radians (project conventions)."""

    roll: float
    pitch: float
    yaw: float


def step_times(line: ScanLine) -> np.ndarray:
    """Device time of every range of a line: t_line + k * LRF_STEP_S for step k."""
    times: np.ndarray = line.t_s + line.step_indices() * LRF_STEP_S
    return times


def line_window(line: ScanLine) -> tuple[float, float]:
    """(first, last) device time of the line's measured steps."""
    steps = line.step_indices()
    if len(steps) == 0:
        return line.t_s, line.t_s
    return line.t_s + float(steps[0]) * LRF_STEP_S, line.t_s + float(steps[-1]) * LRF_STEP_S


class Pairing:
    """Attitude and tilt buffers, and the attitude/tilt of a scan line at its own time."""

    def __init__(self, max_samples: int = 4096, tolerance_s: float = DEFAULT_TOLERANCE_S,
                 average_attitude: bool = False) -> None:
        self.attitude = TimeSeries(3, (True, True, True), max_samples, tolerance_s)
        self.tilt = TimeSeries(1, (False,), max_samples, tolerance_s)
        self.average_attitude = average_attitude

    def add_attitude(self, sample: AttitudeSample) -> None:
        """Buffer an attitude sample."""
        self.attitude.append(sample.t_s, (sample.roll_rad, sample.pitch_rad, sample.yaw_rad))

    def add_tilt(self, sample: TiltSample) -> None:
        """Buffer a tilt sample."""
        self.tilt.append(sample.t_s, (sample.tilt_rad,))

    def attitude_at(self, t_s: float) -> Attitude | None:
        """Interpolated attitude at a time; None if not buffered yet."""
        v = self.attitude.at(t_s)
        return None if v is None else Attitude(*(float(x) for x in v))

    def attitude_mean(self, t0: float, t1: float) -> Attitude | None:
        """Time-averaged attitude over [t0, t1]; None if not buffered yet."""
        v = self.attitude.mean(t0, t1)
        return None if v is None else Attitude(*(float(x) for x in v))

    def attitude_changed(self, t0: float, t1: float, threshold_rad: float) -> bool | None:
        """Whether any attitude angle varied by more than threshold over [t0, t1]; None if not yet."""
        spread = self.attitude.spread(t0, t1)
        return None if spread is None else bool(spread.max() > threshold_rad)

    @overload
    def tilt_at(self, t_s: float) -> float | None: ...

    @overload
    def tilt_at(self, t_s: np.ndarray) -> np.ndarray | float | None: ...

    def tilt_at(self, t_s: float | np.ndarray) -> np.ndarray | float | None:
        """Interpolated tilt at time(s); None if not buffered yet."""
        v = self.tilt.at(t_s)
        if v is None:
            return None
        return float(v[0]) if np.ndim(t_s) == 0 else v[..., 0]

    def covers(self, line: ScanLine) -> bool:
        """Whether both buffers cover the line's window."""
        t0, t1 = line_window(line)
        return self.attitude.covers(t0, t1) and self.tilt.covers(t0, t1)

    def too_late(self, line: ScanLine) -> bool:
        """Whether the line starts before the buffered data, so it can never be paired."""
        t0 = line_window(line)[0]
        return any(
            b.t_first is not None and t0 < b.t_first - b.tolerance_s for b in (self.attitude, self.tilt)
        )

    def line_tilt(self, line: ScanLine) -> np.ndarray | None:
        """Tilt of every range of a line at its own step time; None if not buffered yet."""
        if not len(line.ranges_mm):
            return np.empty(0) if self.tilt.covers(line.t_s) else None
        v = self.tilt.at(step_times(line))
        return None if v is None else v[..., 0]

    def line_attitude(self, line: ScanLine) -> Attitude | None:
        """Attitude for a line: the window average, or the value at the window's middle."""
        t0, t1 = line_window(line)
        if not self.attitude.covers(t0, t1):
            return None
        if self.average_attitude:
            return self.attitude_mean(t0, t1)
        return self.attitude_at(0.5 * (t0 + t1))

