"""What a matcher says about one scan line: the rover's position along Y, the travel (eq. 3) and its sigma.

Every matcher returns one; the travel stage, the slip filter and the onboard results read it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class AttitudeFit:
    """Attitude correction a matcher fitted for a line (rad): the level points turned by
    Rz(yaw) Ry(roll) Rx(pitch) lie on the map; each with its posterior std (prior: the sensor's)."""

    pitch_rad: float
    roll_rad: float
    yaw_rad: float
    sigma_pitch_rad: float
    sigma_roll_rad: float
    sigma_yaw_rad: float
    z_m: float = math.nan
    """The rover height fitted with them (map frame): a pitch error at distance D lifts a line by D x it."""


@dataclass(frozen=True)
class TravelEstimate:
    """Rover position along Y (y_m, standing-map frame), travel d_m by eq. 3 and std sigma_m of y_m."""

    t_s: float
    y_m: float
    d_m: float
    sigma_m: float
    valid: bool
    reason: str = ""
    z_m: float = math.nan
    attitude: AttitudeFit | None = None
    """The fitted attitude correction (matchers that fit one: dense), else None."""

    @classmethod
    def invalid(cls, t_s: float, reason: str) -> TravelEstimate:
        """A flagged no-estimate: NaN numbers and the reason."""
        return cls(t_s, math.nan, math.nan, math.nan, False, reason)
