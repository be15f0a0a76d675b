"""The bench's own forward geometry of the tilting LRF (independent of the estimator's geometry).

Rover frame of docs/conventions.md: X right, Y forward, Z up. Tilt axis parallel to X through
a = (0, 0, h); optical axis d0 = (0, sin tilt, -cos tilt); pan psi positive to the left (-X):
u = cos(psi) d0 - sin(psi) x_hat; ranges are measured from c = a + l_gap d0.
"""

from __future__ import annotations

import numpy as np


def pan_angles_rad(steps: int, first_step_deg: float, step_deg: float) -> np.ndarray:
    """Pan angle of every step (step 0 at first_step_deg, positive to the left)."""
    return np.deg2rad(first_step_deg + step_deg * np.arange(steps))


def beams_rover(
    tilt_rad: np.ndarray, pan_rad: np.ndarray, mount_height_m: float, l_gap_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Origins c (N,3) and unit directions u (N,3) of N beams in the rover frame."""
    tilt = np.asarray(tilt_rad, dtype=float)
    pan = np.asarray(pan_rad, dtype=float)
    sin_t, cos_t = np.broadcast_arrays(np.sin(tilt), np.cos(tilt))
    n = np.broadcast_shapes(tilt.shape, pan.shape)[0]
    d0 = np.zeros((n, 3))
    d0[:, 1] = sin_t
    d0[:, 2] = -cos_t
    origin = l_gap_m * d0
    origin[:, 2] += mount_height_m
    u = np.cos(pan)[:, None] * d0
    u[:, 0] -= np.sin(pan)
    return origin, u


def beams_world(
    pos: np.ndarray, rot: np.ndarray, origin_rover: np.ndarray, u_rover: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Beams taken to the world by world_from_rover poses (pos (N,3), rot (N,3,3)), one per beam."""
    origin = pos + np.einsum("nij,nj->ni", rot, origin_rover)
    u = np.einsum("nij,nj->ni", rot, u_rover)
    return origin, u


def frames_from_poses(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """(N, 12) rows of world_from_rover poses (pos (N,3), rot (N,3,3)): the origin, then the x, y, z axes."""
    return np.concatenate([pos, np.asarray(rot, dtype=float).transpose(0, 2, 1).reshape(-1, 9)], axis=1)


def beams_from_frames(frames: np.ndarray, tilt_rad: np.ndarray, cos_pan: np.ndarray, sin_pan: np.ndarray,
                      mount_height_m: float, l_gap_m: float) -> tuple[np.ndarray, np.ndarray]:
    """beams_world of beams_rover; each beam's rover frame a row of ``frames_from_poses``, pan as cos, sin.

    Computed on the frames' transpose (each component one contiguous row), the same products and sums.
    """
    sin_t, cos_t = np.sin(tilt_rad), np.cos(tilt_rad)
    f = frames.T.copy()
    x_axis, y_axis, z_axis = f[3:6], f[6:9], f[9:12]
    origin = f[0:3] + (l_gap_m * sin_t) * y_axis + (mount_height_m - l_gap_m * cos_t) * z_axis
    u = (-sin_pan) * x_axis + (cos_pan * sin_t) * y_axis - (cos_pan * cos_t) * z_axis
    return origin.T.copy(), u.T.copy()
