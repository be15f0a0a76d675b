"""Decoded device samples: what a driver (or the bench in direct mode) hands to the onboard pipeline.

Every sample carries the time of the device that produced it, in seconds (``t_s``).
Angles are radians inside the project; the codecs convert from the devices' units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LRF_FIRST_STEP = 0
"""First step of a UXM-30LX-EW scan line (AMIN)."""
LRF_LAST_STEP = 760
"""Last step of a UXM-30LX-EW scan line (AMAX)."""
LRF_STEPS = LRF_LAST_STEP - LRF_FIRST_STEP + 1
"""Steps of one scan line (761: 0..760, 0.25 deg apart)."""
LRF_FRONT_STEP = 380
"""Step that looks along the LRF's optical axis (AFRT)."""
LRF_STEPS_PER_REV = 1440
"""Angular resolution: steps in a full turn (ARES)."""
LRF_STEP_RAD = np.deg2rad(0.25)
"""Angle between two steps (360 deg / ARES)."""
LRF_SCAN_RPM = 1200
"""Pan motor speed (SCAN)."""
LRF_ROTATION_S = 60.0 / LRF_SCAN_RPM
"""One pan rotation, and so the time between two scan lines (0.05 s: lines at 20 Hz)."""
LRF_STEP_S = LRF_ROTATION_S / LRF_STEPS_PER_REV
"""Time between two steps within a rotation."""
LRF_DMIN_MM = 100
"""Ranges below this are error codes, not distances."""
LRF_NO_ECHO_MM = 1
"""Value reported for a step with no echo (beyond range, or nothing hit)."""
LRF_TOO_NEAR_MM = 2
"""Value reported for a step whose target is nearer than DMIN."""


@dataclass(frozen=True, eq=False)
class ScanLine:
    """One pan rotation of the LRF: ranges from ``first_step`` on; ``t_s`` is the time of step 0."""

    t_s: float
    ranges_mm: np.ndarray
    first_step: int = 0
    cluster: int = 1

    def step_indices(self) -> np.ndarray:
        """Step number of each range value (the first step of each cluster)."""
        return self.first_step + self.cluster * np.arange(len(self.ranges_mm))


@dataclass(frozen=True)
class AttitudeSample:
    """Attitude of the rover body from the attitude sensor (project frame conventions)."""

    t_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate: float = 0.0
    pitch_rate: float = 0.0
    yaw_rate: float = 0.0


@dataclass(frozen=True)
class TiltSample:
    """Tilt angle of the LRF, measured from the downward vertical."""

    t_s: float
    tilt_rad: float


@dataclass(frozen=True)
class WheelSample:
    """Encoder counts of the wheels (FL, FR, RL, RR order; None for a missing wheel)."""

    t_s: float
    counts: tuple[int | None, ...]
