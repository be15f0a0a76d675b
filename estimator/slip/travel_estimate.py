"""What a matcher says about one scan line: the rover's position along Y, the travel (eq. 3) and its sigma.

Every matcher returns one; the travel stage, the slip filter and the onboard results read it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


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

    @classmethod
    def invalid(cls, t_s: float, reason: str) -> TravelEstimate:
        """A flagged no-estimate: NaN numbers and the reason."""
        return cls(t_s, math.nan, math.nan, math.nan, False, reason)
