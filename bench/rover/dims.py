"""The rover's nominal dimensions (paper Table 2; docs/conventions.md), shared by terrain and rover."""

from __future__ import annotations

TREAD_M = 0.54
"""Distance between the left and right wheel centres."""
WHEEL_BASE_M = 0.8
"""Distance between the front and rear axles."""
WHEEL_RADIUS_M = 0.091
"""Wheel radius (diameter 182 mm)."""
WHEEL_NAMES = ("front_left", "front_right", "rear_left", "rear_right")
"""Wheel order of every per-wheel tuple in the project."""
WHEEL_XY_M = {
    "front_left": (-TREAD_M / 2, 0.0),
    "front_right": (TREAD_M / 2, 0.0),
    "rear_left": (-TREAD_M / 2, -WHEEL_BASE_M),
    "rear_right": (TREAD_M / 2, -WHEEL_BASE_M),
}
"""Wheel contact points in the rover frame (origin between the front contacts), X right, Y forward."""
DEFAULT_SPEED_M_S = 0.02
"""Commanded speed (2 cm/s)."""
