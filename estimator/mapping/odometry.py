"""Wheel odometry and the dead-reckoned pose of the rover frame in the start-level frame.

The start-level frame is the level frame of the rover at the first sample, with yaw counted
from the yaw at that sample. The position integrates each travel increment along the rover's
forward direction in that frame; the increment may come from the wheel encoders or from
outside (e.g. the slip estimator) through :func:`advance_pose` / :meth:`Odometry.add_travel`.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from estimator.constants import WHEEL_COUNTS_PER_REV, WHEEL_RADIUS_M
from estimator.errors import ConfigError
from estimator.geometry.frames import lerp_angle, wrap_angle
from estimator.protocols.samples import WheelSample
from estimator.validation import Validated, choice, integer, number


def _body_forward(pitch: float, yaw: float) -> np.ndarray:
    """Forward axis of the rover in the level frame (roll leaves it unchanged)."""
    c = math.cos(pitch)
    return np.array([-math.sin(yaw) * c, math.cos(yaw) * c, math.sin(pitch)])


def _horizontal(pitch: float, yaw: float) -> np.ndarray:
    """Heading in the horizontal plane, ignoring pitch."""
    return np.array([-math.sin(yaw), math.cos(yaw), 0.0])


FORWARD_MODES: dict[str, Callable[[float, float], np.ndarray]] = {
    "body_forward": _body_forward,
    "horizontal": _horizontal,
}
"""Registry of the directions along which travel is integrated, by name."""


def forward_direction(pitch: float, yaw: float, mode: str = "body_forward") -> np.ndarray:
    """Unit direction of travel in the start-level frame for a mode of FORWARD_MODES."""
    try:
        return FORWARD_MODES[mode](pitch, yaw)
    except KeyError:
        raise ConfigError(f"odometry mode {mode!r} is unknown; valid: {sorted(FORWARD_MODES)}") from None


@dataclass(frozen=True)
class OdometryConfig(Validated):
    """Encoder and wheel constants and the integration mode."""

    counts_per_rev: int = integer(WHEEL_COUNTS_PER_REV, 1, doc="encoder counts per wheel turn")
    wheel_radius_m: float = number(WHEEL_RADIUS_M, 0.0, None, lo_open=True)
    mode: str = choice("body_forward", tuple(FORWARD_MODES), doc="direction the wheel travel advances")
    max_poses: int = integer(4096, 2, doc="poses kept for interpolation")

    @property
    def metres_per_count(self) -> float:
        """Rolling distance of one encoder count."""
        return 2.0 * math.pi * self.wheel_radius_m / self.counts_per_rev


@dataclass(frozen=True)
class Pose:
    """Rover-frame origin in the start-level frame, yaw from the start, and cumulative travel."""

    t_s: float
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    travel_m: float = 0.0


def wheel_travel(prev: WheelSample, cur: WheelSample, config: OdometryConfig) -> float | None:
    """Mean rolling distance of the wheels present in both samples; None if there are none."""
    deltas = [
        c - p for p, c in zip(prev.counts, cur.counts, strict=False) if p is not None and c is not None
    ]
    if not deltas:
        return None
    return float(np.mean(deltas)) * config.metres_per_count


def advance_pose(pose: Pose, t_s: float, travel_m: float, pitch: float, yaw: float, mode: str) -> Pose:
    """Pose after moving travel_m along the forward direction given by pitch and relative yaw."""
    step = travel_m * forward_direction(pitch, yaw, mode)
    x, y, z = (float(p + d) for p, d in zip(pose.position, step, strict=True))
    return Pose(t_s, (x, y, z), float(wrap_angle(yaw)), pose.travel_m + travel_m)


class Odometry:
    """Dead reckoning from wheel samples or external travel, with a bounded pose history."""

    def __init__(self, config: OdometryConfig | None = None) -> None:
        self.config = config or OdometryConfig()
        self.yaw0: float | None = None
        self._last_wheels: WheelSample | None = None
        self._t: list[float] = []
        self._poses: list[Pose] = []

    @property
    def pose(self) -> Pose | None:
        """The latest pose (None before the first sample)."""
        return self._poses[-1] if self._poses else None

    def start(self, t_s: float, yaw: float) -> None:
        """Fix the start-level frame at time t_s and absolute yaw (once; later calls do nothing)."""
        if self.yaw0 is None:
            self.yaw0 = float(yaw)
            self._record(Pose(t_s))

    def relative_yaw(self, yaw: float) -> float:
        """Yaw counted from the start (the start must be fixed)."""
        return float(wrap_angle(yaw - (self.yaw0 or 0.0)))

    def update(self, sample: WheelSample, pitch: float, yaw: float) -> Pose:
        """Advance by the wheels' travel since the previous sample; pitch and absolute yaw for the step."""
        self.start(sample.t_s, yaw)
        prev, self._last_wheels = self._last_wheels, sample
        travel = 0.0 if prev is None else wheel_travel(prev, sample, self.config)
        return self.add_travel(sample.t_s, travel or 0.0, pitch, yaw)

    def add_travel(self, t_s: float, travel_m: float, pitch: float, yaw: float) -> Pose:
        """Advance by externally supplied travel (pitch and absolute yaw for the step)."""
        self.start(t_s, yaw)
        latest = self._poses[-1]  # start() has recorded one
        pose = advance_pose(latest, t_s, travel_m, pitch, self.relative_yaw(yaw), self.config.mode)
        if t_s <= self._t[-1]:
            pose = Pose(self._t[-1], pose.position, pose.yaw, pose.travel_m)
            self._poses[-1] = pose
            return pose
        self._record(pose)
        return pose

    def _record(self, pose: Pose) -> None:
        """Append a pose to the bounded history."""
        self._t.append(pose.t_s)
        self._poses.append(pose)
        if len(self._t) > self.config.max_poses:
            del self._t[0], self._poses[0]

    def pose_at(self, t_s: float) -> Pose | None:
        """Pose interpolated at t_s; the start pose before the start; None beyond the history."""
        if not self._t or t_s > self._t[-1]:
            return None
        i = bisect.bisect_left(self._t, t_s)
        if i == 0:
            return self._poses[0]
        a, b = self._poses[i - 1], self._poses[i]
        f = (t_s - a.t_s) / (b.t_s - a.t_s)
        x, y, z = (float(pa + f * (pb - pa)) for pa, pb in zip(a.position, b.position, strict=True))
        return Pose(t_s, (x, y, z), float(lerp_angle(a.yaw, b.yaw, f)),
                    a.travel_m + f * (b.travel_m - a.travel_m))
