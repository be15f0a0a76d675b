"""Tilt motor of the LRF: a rate-limited follower of a commanded angle, with plans and a short history.

The tilt angle is measured from the downward vertical (docs/conventions.md): 90 deg looks forward
horizontally, 20 deg is the lowest. Motion is piecewise linear in time; the motor records a knot at
every change of motion, so ``tilt_at`` interpolates the true angle exactly at any recent time. A command
may be given for a later time (``command_at``: a driver that acts at its next control tick): the motor
moves on as before up to that time and turns there, to the exact instant, between physics steps.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.rover.interp import interp_one
from estimator.errors import ConfigError
from estimator.protocols.samples import TiltSample
from estimator.validation import REQUIRED, Problem, Validated, number

if TYPE_CHECKING:
    from bench.world import World  # the world imports its sensors and devices

_EPS_S = 1e-12


@dataclass(frozen=True)
class TiltMotorConfig(Validated):
    """Limits, start angle, sample rate and history length of the tilt motor."""

    rate_deg_s: float = number(7.0, 0.0, None, lo_open=True)
    min_deg: float = number(20.0, 0.0, 180.0)
    max_deg: float = number(90.0, 0.0, 180.0)
    initial_deg: float = number(90.0, 0.0, 180.0)
    sample_hz: float = number(50.0, 0.0, None, lo_open=True)
    history_s: float = number(2.0, 0.0, None, lo_open=True)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The limits are in order and the start angle lies between them."""
        lo, hi, start = values["min_deg"], values["max_deg"], values["initial_deg"]
        if not lo < hi:
            return [("max_deg", f"{hi!r} is not allowed; allowed: above min_deg ({lo!r})")]
        if not lo <= start <= hi:
            return [("initial_deg", f"{start!r} is out of range; allowed {lo:g} <= value <= {hi:g} "
                                    "(min_deg..max_deg)")]
        return []


@dataclass(frozen=True)
class MoveTo:
    """Plan segment: turn to ``target_deg`` at ``rate_deg_s`` (None: the motor's limit)."""

    target_deg: float
    rate_deg_s: float | None = None


@dataclass(frozen=True)
class Hold(Validated):
    """Plan segment: stay at the current angle for ``duration_s``."""

    duration_s: float = number(REQUIRED, 0.0, None)


PlanSegment = MoveTo | Hold


def sweep_plan(from_deg: float = 90.0, to_deg: float = 20.0, rate_deg_s: float | None = None) -> list[MoveTo]:
    """Plan 'go to from_deg, then sweep to to_deg at rate_deg_s' (top to bottom by default)."""
    return [MoveTo(from_deg), MoveTo(to_deg, rate_deg_s)]


def hold_plan(duration_s: float) -> list[Hold]:
    """Plan 'hold the current angle for duration_s'."""
    return [Hold(duration_s)]


class TiltMotor:
    """Rate-limited tilt motor: follows a target or a plan; a sensor emitting TiltSample at sample_hz."""

    def __init__(self, config: TiltMotorConfig | None = None) -> None:
        self.config = config or TiltMotorConfig()
        self._angle_deg = float(self.config.initial_deg)
        self._target_deg = self._angle_deg
        self._rate_deg_s = self.config.rate_deg_s
        self._hold_until_s: float | None = None
        self._plan: list[PlanSegment] = []
        self._t_s: float | None = None
        self._t0_s = 0.0
        self._next_sample = 0
        self._knots_t: list[float] = []
        self._knots_deg: list[float] = []
        self._pending: list[tuple[float, MoveTo]] = []
        """Commands given for a later time (``command_at``), in time order."""

    # ----- commands -------------------------------------------------------------------------------
    @property
    def angle_deg(self) -> float:
        """Angle at the motor's current time."""
        return self._angle_deg

    @property
    def t_s(self) -> float | None:
        """Time up to which the motor has moved (None before start)."""
        return self._t_s

    @property
    def idle(self) -> bool:
        """True when the target is reached, no hold runs and the plan is empty."""
        return self._angle_deg == self._target_deg and self._hold_until_s is None and not self._plan

    def command(self, target_deg: float, rate_deg_s: float | None = None) -> None:
        """Turn to target_deg from now at rate_deg_s (default: the limit); cancels any plan and any command
        given for a later time."""
        self._check(MoveTo(target_deg, rate_deg_s))
        self._pending = []
        self._apply(MoveTo(target_deg, rate_deg_s))

    def command_at(self, t_s: float, target_deg: float, rate_deg_s: float | None = None) -> None:
        """Turn to target_deg at rate_deg_s from simulated time t_s (now if t_s is not later than the
        motor's time); the motion until then is unchanged."""
        move = MoveTo(target_deg, rate_deg_s)
        self._check(move)
        if self._t_s is None or t_s <= self._t_s + _EPS_S:
            self.command(target_deg, rate_deg_s)
            return
        self._pending.append((float(t_s), move))
        self._pending.sort(key=lambda item: item[0])

    @property
    def pending(self) -> tuple[tuple[float, MoveTo], ...]:
        """Commands waiting for their time: (simulated time, move)."""
        return tuple(self._pending)

    def _apply(self, move: MoveTo) -> None:
        self._plan = []
        self._hold_until_s = None
        self._start_move(move)

    def run_plan(self, segments: Iterable[PlanSegment]) -> None:
        """Replace the current motion by a plan of MoveTo / Hold segments, run in order from now."""
        plan = list(segments)
        for segment in plan:
            self._check(segment)
        self._plan = plan
        self._hold_until_s = None
        self._target_deg = self._angle_deg
        self._next_segment()

    def _check(self, segment: PlanSegment) -> None:
        if isinstance(segment, Hold):
            return
        if not isinstance(segment, MoveTo):
            raise ConfigError(f"tilt plan segment {segment!r}: allowed MoveTo or Hold")
        cfg = self.config
        if not (math.isfinite(segment.target_deg) and cfg.min_deg <= segment.target_deg <= cfg.max_deg):
            raise ConfigError(f"tilt target_deg={segment.target_deg!r}: allowed {cfg.min_deg}..{cfg.max_deg}")
        rate = segment.rate_deg_s
        if rate is not None and not (math.isfinite(rate) and 0 < rate <= cfg.rate_deg_s):
            raise ConfigError(f"tilt rate_deg_s={rate!r}: allowed 0 < rate <= {cfg.rate_deg_s} (the limit)")

    def _start_move(self, move: MoveTo) -> None:
        self._target_deg = float(move.target_deg)
        self._rate_deg_s = float(move.rate_deg_s or self.config.rate_deg_s)

    def _next_segment(self) -> None:
        if self._t_s is None:
            return
        while self._plan and self._angle_deg == self._target_deg and self._hold_until_s is None:
            segment = self._plan.pop(0)
            if isinstance(segment, Hold):
                if segment.duration_s > 0:
                    self._hold_until_s = self._t_s + segment.duration_s
            else:
                self._start_move(segment)

    # ----- motion ---------------------------------------------------------------------------------
    def start(self, t_s: float) -> None:
        """Set the motor's start time (time of the first knot and of the first sample)."""
        if self._t_s is not None:
            return
        self._t_s = self._t0_s = float(t_s)
        self._knot()
        self._next_segment()

    def advance(self, t_now_s: float) -> None:
        """Move up to t_now_s (idempotent; starts the motor at t_now_s if not started)."""
        if self._t_s is None:
            self.start(t_now_s)
        while self._pending and self._pending[0][0] <= t_now_s + _EPS_S:
            t_s, move = self._pending.pop(0)
            self._move_until(t_s)
            self._apply(move)
            self._knot()
        self._move_until(t_now_s)
        self._trim()

    def _move_until(self, t_s: float) -> None:
        while self._now_s < t_s - _EPS_S:
            self._step_until(t_s)

    @property
    def _now_s(self) -> float:
        """The motor's time (it has started: the motion methods run after start())."""
        if self._t_s is None:
            raise RuntimeError("the tilt motor has not started")
        return self._t_s

    def _step_until(self, t_now_s: float) -> None:
        t = self._now_s
        if self._hold_until_s is not None:
            end = min(self._hold_until_s, t_now_s)
            self._t_s = end
            if end >= self._hold_until_s - _EPS_S:
                self._hold_until_s = None
                self._knot()
                self._next_segment()
            return
        delta = self._target_deg - self._angle_deg
        if delta == 0.0:
            self._t_s = t_now_s
            self._knot()
            return
        t_reach = t + abs(delta) / self._rate_deg_s
        if t_reach <= t_now_s:
            self._t_s, self._angle_deg = t_reach, self._target_deg
            self._knot()
            self._next_segment()
        else:
            self._angle_deg += math.copysign(self._rate_deg_s * (t_now_s - t), delta)
            self._t_s = t_now_s
            self._knot()

    def _knot(self) -> None:
        t = self._now_s
        if self._knots_t and t <= self._knots_t[-1] + _EPS_S:
            self._knots_t[-1], self._knots_deg[-1] = t, self._angle_deg
            return
        self._knots_t.append(t)
        self._knots_deg.append(self._angle_deg)

    def _trim(self) -> None:
        horizon = self._now_s - self.config.history_s
        if len(self._knots_t) > 64 and self._knots_t[32] < horizon:
            cut = int(np.searchsorted(self._knots_t, horizon)) - 1
            if cut > 0:
                del self._knots_t[:cut], self._knots_deg[:cut]

    def tilt_at(self, t_s: np.ndarray | float) -> np.ndarray | float:
        """True tilt angle in degrees at recent times (clamped to the history's ends)."""
        if not self._knots_t:
            return np.full(np.shape(t_s), self._angle_deg)
        if isinstance(t_s, float | int):  # one time: no conversion of the knots to arrays
            return np.float64(interp_one(float(t_s), self._knots_t, self._knots_deg))
        return np.interp(t_s, self._knots_t, self._knots_deg)

    # ----- sensor ---------------------------------------------------------------------------------
    def update(self, world: World, t_prev_s: float, t_now_s: float) -> list[TiltSample]:
        """Move to t_now_s and return the TiltSample due in (t_prev_s, t_now_s]."""
        self.start(t_prev_s)
        self.advance(t_now_s)
        period = 1.0 / self.config.sample_hz
        samples = []
        while self._t0_s + self._next_sample * period <= t_now_s + _EPS_S:
            t = self._t0_s + self._next_sample * period
            samples.append(TiltSample(t_s=t, tilt_rad=math.radians(float(self.tilt_at(t)))))
            self._next_sample += 1
        return samples
