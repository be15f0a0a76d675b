"""A tiny stand-in for the bench World (PyBullet DIRECT, flat floor, scripted pose) for sensor tests."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

PHYSICS_DT_S = 1.0 / 240.0

PoseFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def rot_x(angle: np.ndarray) -> np.ndarray:
    """Rx(angle) for an array of angles -> (N,3,3)."""
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros((len(angle), 3, 3))
    r[:, 0, 0] = 1.0
    r[:, 1, 1], r[:, 1, 2], r[:, 2, 1], r[:, 2, 2] = c, -s, s, c
    return r


def rot_y(angle: np.ndarray) -> np.ndarray:
    """Ry(angle) for an array of angles -> (N,3,3)."""
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros((len(angle), 3, 3))
    r[:, 1, 1] = 1.0
    r[:, 0, 0], r[:, 0, 2], r[:, 2, 0], r[:, 2, 2] = c, s, -s, c
    return r


def rot_z(angle: np.ndarray) -> np.ndarray:
    """Rz(angle) for an array of angles -> (N,3,3)."""
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros((len(angle), 3, 3))
    r[:, 2, 2] = 1.0
    r[:, 0, 0], r[:, 0, 1], r[:, 1, 0], r[:, 1, 1] = c, -s, s, c
    return r


def scripted_pose(
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
    start: tuple[float, float, float] = (0.0, 0.0, 0.0),
    angles: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None,
) -> PoseFn:
    """Pose function: constant velocity from ``start``; optional (roll, pitch, yaw)(t) in rad."""

    def pose(t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        pos = np.asarray(start) + t[:, None] * np.asarray(velocity)
        if angles is None:
            rot = np.broadcast_to(np.eye(3), (len(t), 3, 3)).copy()
        else:
            roll, pitch, yaw = (np.broadcast_to(a, t.shape) for a in angles(t))
            rot = rot_z(yaw) @ rot_x(pitch) @ rot_y(roll)
        return pos, rot

    return pose


@dataclass
class StandInClock:
    """Clock with the World's attribute t_s."""

    t_s: float = 0.0


@dataclass
class StandInTruth:
    """Truth recorder with the World's record(channel, t_s, **values)."""

    records: dict[str, list[dict]] = field(default_factory=dict)

    def record(self, channel: str, t_s: float, **values: object) -> None:
        """Store one record."""
        self.records.setdefault(channel, []).append({"t": t_s, **values})


class StandInWorld:
    """PyBullet DIRECT client with a floor at z = 0 and a scripted rover pose."""

    def __init__(self, pose: PoseFn, floor: bool = True) -> None:
        self.client_id = p.connect(p.DIRECT)
        self.clock = StandInClock()
        self.truth = StandInTruth()
        self._pose = pose
        if floor:
            shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self.client_id)
            self.floor_id = p.createMultiBody(0, shape, physicsClientId=self.client_id)

    def rover_pose_at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """world_from_rover (pos (N,3), rot (N,3,3)) at the given times."""
        return self._pose(t_s)

    def run(self, sensors: list, duration_s: float, t0_s: float = 0.0) -> list[list]:
        """Step the clock at 240 Hz for duration_s, calling every sensor; samples per sensor."""
        out: list[list] = [[] for _ in sensors]
        n_steps = round(duration_s / PHYSICS_DT_S)
        for k in range(n_steps):
            t_prev, t_now = t0_s + k * PHYSICS_DT_S, t0_s + (k + 1) * PHYSICS_DT_S
            self.clock.t_s = t_now
            for sensor, samples in zip(sensors, out, strict=True):
                samples.extend(sensor.update(self, t_prev, t_now))
        return out

    def close(self) -> None:
        """Disconnect the PyBullet client."""
        p.disconnect(self.client_id)
