"""Frames and rotations: the project's one module for them (docs/conventions.md).

Frames are right-handed, X right, Y forward, Z up. Attitude: roll about Y (positive: right side
down), pitch about X (positive: nose up), yaw about Z (positive: turn left). Applied roll first,
then pitch, then yaw: ``level_from_rover = Rz(yaw) @ Rx(pitch) @ Ry(roll)``.

Functions accept scalars or arrays of angles; an array of N angles gives (N, 3, 3) matrices.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
"""An array of float64 (points, matrices, angles)."""

TWO_PI = 2.0 * np.pi


def _stack(rows: list[list[np.ndarray]]) -> np.ndarray:
    """Build (..., 3, 3) matrices from nested rows of broadcastable arrays."""
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def rot_x(angle: float | np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` about X (right-hand rule): (3,3), or (N,3,3) for N angles."""
    a = np.asarray(angle, dtype=float)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return _stack([[o, z, z], [z, c, -s], [z, s, c]])


def rot_y(angle: float | np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` about Y (right-hand rule): (3,3), or (N,3,3) for N angles."""
    a = np.asarray(angle, dtype=float)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return _stack([[c, z, s], [z, o, z], [-s, z, c]])


def rot_z(angle: float | np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` about Z (right-hand rule): (3,3), or (N,3,3) for N angles."""
    a = np.asarray(angle, dtype=float)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return _stack([[c, -s, z], [s, c, z], [z, z, o]])


def level_from_rover(
    roll: float | np.ndarray, pitch: float | np.ndarray, yaw: float | np.ndarray = 0.0
) -> FloatArray:
    """Rotation taking rover-frame vectors to the level frame: Rz(yaw) @ Rx(pitch) @ Ry(roll)."""
    roll, pitch, yaw = np.broadcast_arrays(
        np.asarray(roll, float), np.asarray(pitch, float), np.asarray(yaw, float)
    )
    R: FloatArray = rot_z(yaw) @ rot_x(pitch) @ rot_y(roll)
    return R


def rover_from_level(
    roll: float | np.ndarray, pitch: float | np.ndarray, yaw: float | np.ndarray = 0.0
) -> np.ndarray:
    """Inverse (transpose) of :func:`level_from_rover`."""
    return np.swapaxes(level_from_rover(roll, pitch, yaw), -1, -2)


def attitude_from_rotation(R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(roll, pitch, yaw) of a level_from_rover matrix (3,3) or stack (N,3,3); pitch in [-pi/2, pi/2]."""
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"rotation must have shape (..., 3, 3), got {R.shape}")
    pitch = np.arcsin(np.clip(R[..., 2, 1], -1.0, 1.0))
    roll = np.arctan2(-R[..., 2, 0], R[..., 2, 2])
    yaw = np.arctan2(-R[..., 0, 1], R[..., 1, 1])
    return roll, pitch, yaw


def apply(R: np.ndarray, points: np.ndarray) -> FloatArray:
    """Rotate (N,3) points by one (3,3) matrix, or row-wise by (N,3,3) matrices."""
    points = np.asarray(points, dtype=float)
    R = np.asarray(R, dtype=float)
    out: FloatArray = points @ R.T if R.ndim == 2 else np.einsum("nij,nj->ni", R, points)
    return out


def wrap_angle(angle: float | np.ndarray) -> float | FloatArray:
    """Wrap angles to [-pi, pi) (a scalar gives a numpy float)."""
    wrapped: float | FloatArray = (np.asarray(angle, dtype=float) + np.pi) % TWO_PI - np.pi
    return wrapped


def unwrap_angles(angles: np.ndarray) -> np.ndarray:
    """Remove 2 pi jumps from a time series of angles (numpy.unwrap)."""
    return np.unwrap(np.asarray(angles, dtype=float))


def lerp_angle(a0: float | np.ndarray, a1: float | np.ndarray,
               fraction: float | np.ndarray) -> float | FloatArray:
    """Interpolate from a0 to a1 along the shorter way round; result wrapped to [-pi, pi)."""
    a0 = np.asarray(a0, dtype=float)
    return wrap_angle(a0 + wrap_angle(np.asarray(a1, dtype=float) - a0) * fraction)
