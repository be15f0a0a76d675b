"""Scan-line geometry of the tilting LRF and attitude compensation (paper section 3.1, equation 1).

Follows docs/conventions.md exactly: tilt axis parallel to rover X through a = (0, 0, h); optical
axis d0 = (0, sin theta_L, -cos theta_L); pan rotation centre c = a + l_gap d0; step k looks at
psi_k = (k - front_step) * step, positive to the left, u_k = cos psi_k d0 - sin psi_k x_hat;
the measured point is p_k = c + r_k u_k.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimator.constants import LRF_L_GAP_M, LRF_MOUNT_HEIGHT_M, LRF_STEP_DEG
from estimator.geometry.frames import apply, level_from_rover
from estimator.protocols.samples import LRF_DMIN_MM, LRF_FRONT_STEP, LRF_STEPS, ScanLine
from estimator.validation import Problem, Validated, integer, number


@dataclass(frozen=True)
class LrfGeometry(Validated):
    """Mounting and scanning geometry of the LRF on the rover."""

    mount_height_m: float = number(LRF_MOUNT_HEIGHT_M, 0.0, None, lo_open=True, doc="tilt axis height")
    l_gap_m: float = number(LRF_L_GAP_M, 0.0, None, doc="tilt axis to pan centre along the optical axis")
    steps: int = integer(LRF_STEPS, 1, doc="steps of one line")
    front_step: int = integer(LRF_FRONT_STEP, 0, doc="the step looking straight ahead")
    step_deg: float = number(LRF_STEP_DEG, 0.0, 1.0, lo_open=True, doc="pan angle between two steps")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The steps span at most one turn, and the front step is one of them."""
        steps, step_deg, front = values["steps"], values["step_deg"], values["front_step"]
        if steps * step_deg > 360.0:
            return [("steps", f"{steps!r} x step_deg {step_deg!r} is not allowed; allowed: a span of at "
                              "most 360 deg")]
        if front >= steps:
            return [("front_step", f"{front!r} is out of range; allowed 0 <= value <= {steps - 1} "
                                   "(steps - 1)")]
        return []

    @property
    def step_rad(self) -> float:
        """Pan angle between two steps in radians."""
        return math.radians(self.step_deg)

    def pan_rad(self, steps: np.ndarray) -> np.ndarray:
        """Pan angle psi_k of step numbers (positive to the rover's left)."""
        pan: np.ndarray = (np.asarray(steps, dtype=float) - self.front_step) * self.step_rad
        return pan


DEFAULT_GEOMETRY = LrfGeometry()
"""The UXM-30LX-EW on the paper's rover."""


def rover_from_scan(
    ranges_m: np.ndarray,
    steps: np.ndarray,
    tilt_rad: float | np.ndarray,
    geometry: LrfGeometry = DEFAULT_GEOMETRY,
) -> np.ndarray:
    """Points (N,3) in the rover frame of ranges at step numbers; tilt is a scalar or one per range."""
    r = np.asarray(ranges_m, dtype=float)
    psi = geometry.pan_rad(steps)
    tilt = np.broadcast_to(np.asarray(tilt_rad, dtype=float), r.shape)
    st, ct = np.sin(tilt), np.cos(tilt)
    cp, sp = np.cos(psi), np.sin(psi)
    gap, h = geometry.l_gap_m, geometry.mount_height_m
    out = np.empty((*r.shape, 3))
    out[..., 0] = -r * sp
    out[..., 1] = (gap + r * cp) * st
    out[..., 2] = h - (gap + r * cp) * ct
    return out


def level_points(
    points_rover: np.ndarray,
    roll: float,
    pitch: float,
    yaw: float = 0.0,
    pivot: np.ndarray | None = None,
) -> np.ndarray:
    """Attitude compensation (equation 1): rover-frame points (N,3) turned into the level frame.

    ``pivot`` (a rover-frame point, default the origin) is the point the rotation turns about:
    ``R (p - pivot) + pivot``.
    """
    rot = level_from_rover(roll, pitch, yaw)
    if pivot is None:
        return apply(rot, points_rover)
    centre = np.asarray(pivot, dtype=float).reshape(3)
    turned: np.ndarray = apply(rot, np.asarray(points_rover, dtype=float) - centre) + centre
    return turned


@dataclass(frozen=True, eq=False)
class ScanPoints:
    """Valid points of one scan line in the rover frame and attitude-compensated, with the mask."""

    uncompensated: np.ndarray
    compensated: np.ndarray
    valid: np.ndarray
    steps: np.ndarray

    def __len__(self) -> int:
        return len(self.steps)


def valid_ranges(ranges_mm: np.ndarray) -> np.ndarray:
    """Mask of ranges that are distances (values below LRF_DMIN_MM are error codes)."""
    return np.asarray(ranges_mm) >= LRF_DMIN_MM


def scan_line_points(
    line: ScanLine,
    tilt_rad: float | np.ndarray,
    roll: float,
    pitch: float,
    yaw: float = 0.0,
    geometry: LrfGeometry = DEFAULT_GEOMETRY,
) -> ScanPoints:
    """Points of a ScanLine with and without attitude compensation; tilt scalar or one per range."""
    ranges_mm = np.asarray(line.ranges_mm)
    valid = valid_ranges(ranges_mm)
    steps = line.step_indices()[valid]
    tilt = np.asarray(tilt_rad, dtype=float)
    if tilt.ndim:
        if tilt.shape != ranges_mm.shape:
            raise ValueError(f"tilt_rad has shape {tilt.shape}, the line has {ranges_mm.shape} ranges")
        tilt = tilt[valid]
    rover = rover_from_scan(ranges_mm[valid] * 1e-3, steps, tilt, geometry)
    return ScanPoints(rover, level_points(rover, roll, pitch, yaw), valid, steps)
