"""The timeline of every scenario: its phases in simulated seconds, derived from the scenario file.

The rover stands while the LRF sweeps its whole tilt range (the standing reference scan), stands
while the tilt returns to the moving plan's start angle, then drives for ``duration_s``.
This is the nominal timeline, known before a run (the world's slip profile and disturbance start at
its ``move_start_s``); in both modes the onboard controller plays the plan, and a run is judged on
the controller's own phases (scenarios.format.onboard.timeline_of_phases).
"""

from __future__ import annotations

from dataclasses import dataclass

from scenarios.format.schema import Scenario

REFERENCE_FROM_DEG = 90.0
REFERENCE_TO_DEG = 20.0
SETTLE_MARGIN_S = 0.2
TILT_RATE_DEG_S = 7.0
"""The tilt motor's rate limit, used for the reference sweep and the return."""


@dataclass(frozen=True)
class Timeline:
    """Phase boundaries in simulated seconds."""

    reference_start_s: float
    reference_end_s: float
    move_start_s: float
    move_end_s: float

    def phase(self, t_s: float) -> str:
        """'reference', 'return', 'moving' or 'after' for a time."""
        if t_s < self.reference_end_s:
            return "reference"
        if t_s < self.move_start_s:
            return "return"
        return "moving" if t_s < self.move_end_s else "after"


def move_times(scn: Scenario) -> tuple[float, float]:
    """Durations at the tilt motor's full rate: the reference sweep and the return to start_deg."""
    sweep_deg = REFERENCE_FROM_DEG - REFERENCE_TO_DEG if scn.tilt.reference == "sweep" else 0.0
    ref_s = sweep_deg / TILT_RATE_DEG_S
    back_from = REFERENCE_TO_DEG if ref_s else REFERENCE_FROM_DEG
    return ref_s, abs(scn.tilt.start_deg - back_from) / TILT_RATE_DEG_S


def timeline_of(scn: Scenario) -> Timeline:
    """Phase times: reference sweep, return to the start angle, moving part (each plus a settle margin)."""
    ref_s, return_s = move_times(scn)
    ref_end = ref_s + SETTLE_MARGIN_S
    move_start = ref_end + return_s + SETTLE_MARGIN_S
    return Timeline(0.0, ref_end, move_start, move_start + scn.duration_s)
