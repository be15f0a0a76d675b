"""Ring buffer of the chassis pose at each physics step, interpolated at any recent time."""

from __future__ import annotations

import math

import numpy as np

from bench.rotations import matrix_from_quat
from bench.rover.build import BASE_FROM_ROVER_M
from estimator.errors import ConfigError


def slerp(q0: np.ndarray, q1: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Spherical interpolation between quaternion arrays (N, 4) at fractions f (N,)."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-6
    sin_t = np.where(small, 1.0, np.sin(theta))
    w0 = np.where(small, 1 - f, np.sin((1 - f) * theta) / sin_t)
    w1 = np.where(small, f, np.sin(f * theta) / sin_t)
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


class PoseHistory:
    """Times, base positions and quaternions of the last ``capacity`` physics steps."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        # Each sample is written twice (at i and i + capacity), so the last ``capacity`` samples
        # are always one contiguous view, oldest first, without copying.
        self._t = np.zeros(2 * capacity)
        self._pos = np.zeros((2 * capacity, 3))
        self._quat = np.zeros((2 * capacity, 4))
        self._n = 0

    def append(self, t_s: float, pos: tuple, quat: tuple) -> None:
        """Store the base pose at one step (times must increase)."""
        i = self._n % self.capacity
        for j in (i, i + self.capacity):
            self._t[j] = t_s
            self._pos[j] = pos
            self._quat[j] = quat
        self._n += 1

    def _ordered(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stored arrays, oldest first (views)."""
        if self._n <= self.capacity:
            sl = slice(0, self._n)
        else:
            start = self._n % self.capacity
            sl = slice(start, start + self.capacity)
        return self._t[sl], self._pos[sl], self._quat[sl]

    @property
    def span_s(self) -> tuple[float, float]:
        """Oldest and newest stored times."""
        t, _, _ = self._ordered()
        return float(t[0]), float(t[-1])

    def rover_pose_at(self, t_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """world_from_rover at times ``t_s``: positions (N, 3), rotations (N, 3, 3)."""
        t, pos, quat = self._ordered()
        tq = np.atleast_1d(np.asarray(t_s, dtype=float))
        if len(t) == 0 or tq.min() < t[0] - 1e-9 or tq.max() > t[-1] + 1e-9:
            raise ConfigError(f"rover_pose_at: times {tq.min():.4f}..{tq.max():.4f} s outside the "
                              f"stored history {t[0] if len(t) else None}..{t[-1] if len(t) else None} s")
        if len(tq) <= SMALL_QUERY and len(t) > 1:
            poses = [_pose_one(t, pos, quat, float(x)) for x in tq]
            return np.array([q[0] for q in poses]), np.array([q[1] for q in poses])
        if len(t) == 1:
            i0 = i1 = np.zeros(len(tq), dtype=int)
            f = np.zeros(len(tq))
        else:
            i1 = np.clip(np.searchsorted(t, tq), 1, len(t) - 1)
            i0 = i1 - 1
            f = np.clip((tq - t[i0]) / (t[i1] - t[i0]), 0.0, 1.0)
        rot = matrix_from_quat(slerp(quat[i0], quat[i1], f))
        base = pos[i0] + f[:, None] * (pos[i1] - pos[i0])
        return base + rot @ BASE_FROM_ROVER_M, rot


SMALL_QUERY = 4
"""Queries of at most this many times take the scalar path (numpy's overhead dominates there)."""
_OFFSET = tuple(float(v) for v in BASE_FROM_ROVER_M)


def _slerp_one(q0: tuple, q1: tuple, f: float) -> tuple[float, float, float, float]:
    """Spherical interpolation of two unit quaternions (x, y, z, w), scalar arithmetic."""
    dot = sum(a * b for a, b in zip(q0, q1, strict=True))
    if dot < 0:
        q1, dot = tuple(-v for v in q1), -dot
    theta = math.acos(min(dot, 1.0))
    if theta < 1e-6:
        w0, w1 = 1.0 - f, f
    else:
        sin_t = math.sin(theta)
        w0, w1 = math.sin((1 - f) * theta) / sin_t, math.sin(f * theta) / sin_t
    q = [w0 * a + w1 * b for a, b in zip(q0, q1, strict=True)]
    norm = math.sqrt(sum(v * v for v in q))
    return q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm


def _matrix_one(q: tuple) -> list[list[float]]:
    """Rotation matrix of one unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]


def _pose_one(t: np.ndarray, pos: np.ndarray, quat: np.ndarray, x: float) -> tuple[list, list]:
    """world_from_rover at one time: the same interpolation as the vectorised path, in scalars."""
    i1 = min(max(int(np.searchsorted(t, x)), 1), len(t) - 1)
    i0 = i1 - 1
    t0, t1 = float(t[i0]), float(t[i1])
    f = min(max((x - t0) / (t1 - t0), 0.0), 1.0)
    rot = _matrix_one(_slerp_one(tuple(quat[i0].tolist()), tuple(quat[i1].tolist()), f))
    p0, p1 = pos[i0].tolist(), pos[i1].tolist()
    base = [a + f * (b - a) for a, b in zip(p0, p1, strict=True)]
    return [base[r] + sum(rot[r][c] * _OFFSET[c] for c in range(3)) for r in range(3)], rot
