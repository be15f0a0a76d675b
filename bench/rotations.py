"""The bench's rotations in the project's convention (docs/conventions.md), kept apart from the estimator's.

world_from_rover = Rz(yaw) @ Rx(pitch) @ Ry(roll): roll about Y, pitch about X, yaw about Z. The
bench has its own copy on purpose: the truth must not share code with the estimator it judges.
"""

from __future__ import annotations

import math

import numpy as np


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) in (x, y, z, w) order."""
    q = np.asarray(q, dtype=float)
    q = q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty((*q.shape[:-1], 3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_one(q: tuple | list) -> np.ndarray:
    """matrix_from_quat of one quaternion (x, y, z, w) computed in floats: the same matrix bit for bit."""
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def attitude_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """world_from_rover = Rz(yaw) Rx(pitch) Ry(roll)."""
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    ry = np.array([[cr, 0.0, sr], [0.0, 1.0, 0.0], [-sr, 0.0, cr]])
    return rz @ rx @ ry


def attitude_from_matrix(rot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(roll, pitch, yaw) in rad of world_from_rover matrices (..., 3, 3)."""
    rot = np.asarray(rot, dtype=float)
    pitch = np.arcsin(np.clip(rot[..., 2, 1], -1.0, 1.0))
    roll = np.arctan2(-rot[..., 2, 0], rot[..., 2, 2])
    yaw = np.arctan2(-rot[..., 0, 1], rot[..., 1, 1])
    return roll, pitch, yaw


def attitude_one(rot: list[list[float]]) -> tuple[float, float, float]:
    """attitude_from_matrix of one matrix given as nested lists, in floats (no numpy call)."""
    pitch = math.asin(min(max(rot[2][1], -1.0), 1.0))
    return math.atan2(-rot[2][0], rot[2][2]), pitch, math.atan2(-rot[0][1], rot[1][1])


def euler_from_matrix(rot: np.ndarray) -> np.ndarray:
    """attitude_from_matrix stacked: (..., 3, 3) -> (..., 3) as (roll, pitch, yaw)."""
    return np.stack(attitude_from_matrix(rot), axis=-1)
