"""The rover's nominal dimensions (paper Table 2; docs/conventions.md), shared by terrain and rover.

The bench's own truth copy of the rover: the onboard software has its own (estimator/constants.py),
and tests/test_constants_agree.py checks that the two agree. The wheel names are the motors DBC's
(the interface both sides speak), so no map converts between them.
"""

from __future__ import annotations

from estimator.protocols.motors import WHEELS as WHEEL_NAMES

__all__ = ["DEFAULT_SPEED_M_S", "TREAD_M", "WHEEL_BASE_M", "WHEEL_NAMES", "WHEEL_RADIUS_M", "WHEEL_XY_M"]

TREAD_M = 0.54
"""Distance between the left and right wheel centres."""
WHEEL_BASE_M = 0.8
"""Distance between the front and rear axles."""
WHEEL_RADIUS_M = 0.091
"""Wheel radius (diameter 182 mm)."""
WHEEL_XY_M = {
    "FL": (-TREAD_M / 2, 0.0),
    "FR": (TREAD_M / 2, 0.0),
    "RL": (-TREAD_M / 2, -WHEEL_BASE_M),
    "RR": (TREAD_M / 2, -WHEEL_BASE_M),
}
"""Wheel contact points in the rover frame (origin between the front contacts), X right, Y forward."""
DEFAULT_SPEED_M_S = 0.02
"""Commanded speed (2 cm/s)."""
