"""Analytic test data: LRF ranges to a flat floor seen from a rover with a given attitude.

Written from docs/conventions.md directly (not through estimator.geometry.compensation), so the tests check
the estimator against an independent statement of the geometry.
"""

from __future__ import annotations

import numpy as np

H = 1.48
GAP = 0.1015
STEP = np.deg2rad(0.25)


def rot(axis: str, a: float) -> np.ndarray:
    """Right-hand rotation matrix about a named axis."""
    c, s = np.cos(a), np.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def attitude_matrix(roll: float, pitch: float, yaw: float = 0.0) -> np.ndarray:
    """level_from_rover per docs/conventions.md."""
    return rot("z", yaw) @ rot("x", pitch) @ rot("y", roll)


def floor_ranges_m(
    tilt: float | np.ndarray, roll: float, pitch: float, floor_z: float = 0.0, steps: np.ndarray | None = None
) -> np.ndarray:
    """Range of every step to the level plane Z = floor_z (rover origin at level Z = 0); nan if missed."""
    k = np.arange(761) if steps is None else np.asarray(steps)
    psi = (k - 380) * STEP
    tilt = np.broadcast_to(np.asarray(tilt, float), psi.shape)
    d0 = np.stack([np.zeros_like(tilt), np.sin(tilt), -np.cos(tilt)], axis=1)
    u = np.cos(psi)[:, None] * d0 - np.sin(psi)[:, None] * np.array([1.0, 0, 0])
    c = np.array([0, 0, H]) + GAP * d0
    n = attitude_matrix(roll, pitch).T @ np.array([0, 0, 1.0])  # floor normal in the rover frame
    r = (floor_z - c @ n) / (u @ n)
    return np.where(r > 0, r, np.nan)


def floor_ranges_mm(tilt, roll, pitch, floor_z: float = 0.0, max_m: float = 30.0) -> np.ndarray:
    """Integer-free float millimetre ranges; misses and far hits reported as 1 (no echo)."""
    r = floor_ranges_m(tilt, roll, pitch, floor_z)
    return np.where(np.isfinite(r) & (r < max_m), r * 1000.0, 1.0)
