"""The rover's and its devices' constants, written once for the onboard software.

Paper Table 2 and docs/conventions.md. The LRF's scan facts (steps, front step, step angle,
rotation time) are the SCIP interface's and the wheel names the motors DBC's: both live with their
codec (``estimator.protocols``) and are re-exported here, so this module is the one place to look.
The bench keeps its own truth copy (``bench/rover/dims.py``, ``bench/sensors/lrf.py``) on purpose;
``tests/test_constants_agree.py`` checks that the two agree.
"""

from __future__ import annotations

import math

from estimator.protocols.motors import WHEELS as WHEEL_NAMES
from estimator.protocols.samples import (
    LRF_FIRST_STEP,
    LRF_FRONT_STEP,
    LRF_LAST_STEP,
    LRF_ROTATION_S,
    LRF_SCAN_RPM,
    LRF_STEP_RAD,
    LRF_STEP_S,
    LRF_STEPS,
    LRF_STEPS_PER_REV,
)

__all__ = [
    "LRF_FIRST_STEP", "LRF_FRONT_STEP", "LRF_LAST_STEP", "LRF_L_GAP_M", "LRF_MOUNT_HEIGHT_M",
    "LRF_ROTATION_S", "LRF_SCAN_RPM", "LRF_STEPS", "LRF_STEPS_PER_REV", "LRF_STEP_DEG", "LRF_STEP_RAD",
    "LRF_STEP_S", "TREAD_M", "WHEEL_BASE_M", "WHEEL_COUNTS_PER_REV", "WHEEL_NAMES", "WHEEL_RADIUS_M",
]

TREAD_M = 0.54
"""Distance between the left and right wheel centres."""
WHEEL_BASE_M = 0.8
"""Distance between the front and rear axles."""
WHEEL_RADIUS_M = 0.091
"""Wheel radius (diameter 182 mm)."""
WHEEL_COUNTS_PER_REV = 4096
"""Encoder counts per wheel turn of the wheel motor drivers."""
LRF_MOUNT_HEIGHT_M = 1.48
"""Height of the LRF's tilt axis above the front-wheel contact centre."""
LRF_L_GAP_M = 0.1015
"""Distance from the tilt axis to the pan rotation centre, along the optical axis."""
LRF_STEP_DEG = math.degrees(LRF_STEP_RAD)
"""Pan angle between two steps in degrees (0.25)."""
