"""Ring buffer of the chassis pose at each physics step, interpolated at any recent time."""

from __future__ import annotations

import math

import numpy as np

from bench.rotations import matrix_from_quat
from bench.rover.build import BASE_FROM_ROVER_M
from estimator.errors import ConfigError


def slerp(q0: np.ndarray, q1: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Spherical interpolation between quaternion arrays (N, 4) at fractions f (N,)."""
    dot = np.einsum("ij,ij->i", q0, q1)
    neg = dot < 0
    if neg.any():
        q1 = np.where(neg[:, None], -q1, q1)
        dot = np.abs(dot)
    theta = np.arccos(np.minimum(dot, 1.0))
    small = theta < 1e-6
    if small.any():
        sin_t = np.where(small, 1.0, np.sin(theta))
        w0 = np.where(small, 1 - f, np.sin((1 - f) * theta) / sin_t)
        w1 = np.where(small, f, np.sin(f * theta) / sin_t)
    else:
        sin_t = np.sin(theta)
        w0 = np.sin((1 - f) * theta) / sin_t
        w1 = np.sin(f * theta) / sin_t
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.sqrt(np.einsum("ij,ij->i", q, q))[:, None]


def _homogeneous(q: np.ndarray) -> np.ndarray:
    """The rotation matrix (row-major, 9) of a quaternion (x, y, z, w) times its squared norm."""
    x, y, z, w = q
    return np.array([x * x - y * y - z * z + w * w, 2 * (x * y - z * w), 2 * (x * z + y * w),
                     2 * (x * y + z * w), -x * x + y * y - z * z + w * w, 2 * (y * z - x * w),
                     2 * (x * z - y * w), 2 * (y * z + x * w), -x * x - y * y + z * z + w * w])


def _quadratic_form() -> np.ndarray:
    """(16, 9): the rotation matrix (row-major) of a unit quaternion from its outer product (flattened)."""
    eye = np.eye(4)
    m = np.zeros((4, 4, 9))
    for i in range(4):
        m[i, i] = _homogeneous(eye[i])
        for j in range(i + 1, 4):  # polarisation: the cross term q_i q_j, split evenly between (i, j), (j, i)
            cross = _homogeneous(eye[i] + eye[j]) - _homogeneous(eye[i]) - _homogeneous(eye[j])
            m[i, j] = m[j, i] = cross / 2
    return m.reshape(16, 9)


_ROT_OF_QQ = _quadratic_form()
"""Rotation (flattened) = outer(q, q) (flattened) @ this, for a unit quaternion q."""
_OFFSET_OF_QQ = _ROT_OF_QQ.reshape(16, 3, 3) @ BASE_FROM_ROVER_M
"""rotation @ BASE_FROM_ROVER_M = outer(q, q) (flattened) @ this."""
_FRAME_OF_QQ = np.concatenate(
    [_OFFSET_OF_QQ, _ROT_OF_QQ.reshape(16, 3, 3).transpose(0, 2, 1).reshape(16, 9)], axis=1)
"""(16, 12): the rover origin's offset from the base, then the rotation's columns, of outer(q, q)."""


def frames_of(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(N, 12) rover frames of base poses (N, 3) and unit quaternions (N, 4): origin, x, y, z axes (world)."""
    qq = (quat[:, :, None] * quat[:, None, :]).reshape(-1, 16)
    frames = qq @ _FRAME_OF_QQ
    frames[:, :3] += pos
    return frames


def interpolate(t: np.ndarray, pos: np.ndarray, quat: np.ndarray,
                tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """world_from_rover at times tq inside t (len(t) >= 2): positions (N, 3), rotations (N, 3, 3)."""
    i1 = np.searchsorted(t, tq)
    np.clip(i1, 1, len(t) - 1, out=i1)
    i0 = i1 - 1
    t0 = t[i0]
    f = (tq - t0) / (t[i1] - t0)
    np.clip(f, 0.0, 1.0, out=f)
    q = slerp(quat[i0], quat[i1], f)
    qq = (q[:, :, None] * q[:, None, :]).reshape(-1, 16)
    p0 = pos[i0]
    base = p0 + f[:, None] * (pos[i1] - p0)
    return base + qq @ _OFFSET_OF_QQ, (qq @ _ROT_OF_QQ).reshape(-1, 3, 3)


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

    @staticmethod
    def _times(t: np.ndarray, t_s: np.ndarray | float, what: str) -> np.ndarray:
        """The query times as a 1-d array; ConfigError when one lies outside the stored times."""
        tq = np.atleast_1d(np.asarray(t_s, dtype=float))
        if len(t) == 0 or tq.min() < t[0] - 1e-9 or tq.max() > t[-1] + 1e-9:
            raise ConfigError(f"{what}: times {tq.min():.4f}..{tq.max():.4f} s outside the "
                              f"stored history {t[0] if len(t) else None}..{t[-1] if len(t) else None} s")
        return tq

    def rover_frames_at(self, t_s: np.ndarray | float) -> np.ndarray:
        """The rover frame at times ``t_s`` as (N, 12) rows: origin, then the frame's x, y, z axes (world).

        The stored steps' frames interpolated linearly (rover_pose_at's slerp to second order in the
        rotation of one step, about 1e-9 for the bench's steps): a scan line's 761 rays from about 13
        steps' frames with one matrix product.
        """
        t, pos, quat = self._ordered()
        tq = self._times(t, t_s, "rover_frames_at")
        lo = max(int(np.searchsorted(t, tq.min())) - 1, 0)
        hi = min(int(np.searchsorted(t, tq.max())) + 1, len(t))
        knots = frames_of(pos[lo:hi], quat[lo:hi])
        if hi - lo == 1:
            return np.repeat(knots, len(tq), axis=0)
        tk, k, n = t[lo:hi], hi - lo, len(tq)
        i1 = np.searchsorted(tk, tq)
        np.clip(i1, 1, k - 1, out=i1)
        i0 = i1 - 1
        t0 = tk[i0]
        f = (tq - t0) / (tk[i1] - t0)
        np.clip(f, 0.0, 1.0, out=f)
        weights = np.zeros(n * k)  # row r holds 1 - f at i0 and f at i0 + 1 (flat indices: no 2-d gather)
        flat = np.arange(0, n * k, k) + i0
        weights[flat] = 1.0 - f
        weights[flat + 1] = f
        return weights.reshape(n, k) @ knots

    def pose_one(self, t_s: float) -> tuple[list[float], list[list[float]]]:
        """world_from_rover at one time in floats: position, rotation rows (rover_pose_at's values)."""
        t, pos, quat = self._ordered()
        if len(t) < 2:
            position, rotation = self.rover_pose_at(t_s)
            return position[0].tolist(), rotation[0].tolist()
        x = float(t_s)
        if not t[0] - 1e-9 <= x <= t[-1] + 1e-9:
            self._times(t, x, "rover_pose_at")  # raises
        return _pose_one(t, pos, quat, x)

    def rover_pose_at(self, t_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """world_from_rover at times ``t_s``: positions (N, 3), rotations (N, 3, 3)."""
        t, pos, quat = self._ordered()
        if np.ndim(t_s) == 0 and len(t) > 1:  # one time: no array checks
            position, rotation = self.pose_one(float(t_s))
            return np.array([position]), np.array([rotation])
        tq = self._times(t, t_s, "rover_pose_at")
        if len(t) == 1:
            rot = matrix_from_quat(np.repeat(quat[:1], len(tq), axis=0))
            return pos[:1] + rot @ BASE_FROM_ROVER_M, rot
        if len(tq) <= SMALL_QUERY:
            poses = [_pose_one(t, pos, quat, float(x)) for x in tq]
            return np.array([q[0] for q in poses]), np.array([q[1] for q in poses])
        return interpolate(t, pos, quat, tq)


SMALL_QUERY = 4
"""Queries of at most this many times take the scalar path (numpy's overhead dominates there)."""
_OFFSET = tuple(float(v) for v in BASE_FROM_ROVER_M)


def _slerp_one(q0: list[float], q1: list[float], f: float) -> tuple[float, float, float, float]:
    """Spherical interpolation of two unit quaternions (x, y, z, w), scalar arithmetic."""
    x0, y0, z0, w0_ = q0
    x1, y1, z1, w1_ = q1
    dot = x0 * x1 + y0 * y1 + z0 * z1 + w0_ * w1_
    if dot < 0:
        x1, y1, z1, w1_, dot = -x1, -y1, -z1, -w1_, -dot
    theta = math.acos(min(dot, 1.0))
    if theta < 1e-6:
        w0, w1 = 1.0 - f, f
    else:
        sin_t = math.sin(theta)
        w0, w1 = math.sin((1 - f) * theta) / sin_t, math.sin(f * theta) / sin_t
    x, y, z, w = w0 * x0 + w1 * x1, w0 * y0 + w1 * y1, w0 * z0 + w1 * z1, w0 * w0_ + w1 * w1_
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return x / norm, y / norm, z / norm, w / norm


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
    rot = _matrix_one(_slerp_one(quat[i0].tolist(), quat[i1].tolist(), f))
    (a0, a1, a2), (b0, b1, b2) = pos[i0].tolist(), pos[i1].tolist()
    base = (a0 + f * (b0 - a0), a1 + f * (b1 - a1), a2 + f * (b2 - a2))
    ox, oy, oz = _OFFSET
    return [b + (r[0] * ox + r[1] * oy + r[2] * oz) for b, r in zip(base, rot, strict=True)], rot
