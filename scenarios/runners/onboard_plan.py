"""A scenario as the onboard program's configuration, and the onboard's phases as a Timeline.

Both modes run the plan with the onboard's own controller (estimator.onboard.controller): HIL mode
writes these tables to the onboard TOML file of its subprocess, direct mode builds the same config
in-process. The timeline a run is judged on is the controller's, read back from its phase intervals.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

from estimator.onboard.config import EstimatorOptions
from estimator.protocols.samples import LRF_ROTATION_S
from scenarios.format.schema import Scenario
from scenarios.format.timeline import SETTLE_MARGIN_S, Timeline
from scenarios.judging.slip_metrics import travel_config


def plan_table(scn: Scenario) -> dict:
    """The onboard [plan] of a scenario: reference sweep, then the moving tilt plan and the drive."""
    t = scn.tilt
    return {"reference": t.reference == "sweep", "moving": t.plan, "start_deg": t.start_deg,
            "end_deg": t.end_deg, "rate_deg_s": t.rate_deg_s, "speed_m_s": scn.rover.speed_m_s,
            "stops": [list(s) for s in scn.rover.stops], "moving_s": scn.duration_s,
            "settle_s": SETTLE_MARGIN_S}


def estimator_table(scn: Scenario) -> dict:
    """The onboard [estimator] options of a scenario: those the scenario shares with the onboard's."""
    onboard = {f.name for f in dataclasses.fields(EstimatorOptions)}
    return {f.name: getattr(scn.estimator, f.name) for f in dataclasses.fields(scn.estimator)
            if f.name in onboard}


def slip_tables(scn: Scenario) -> dict:
    """The onboard's [slip] and [alarm] tables (the travel stage runs onboard when the scenario asks)."""
    if not scn.estimator.slip:
        return {}
    cfg = travel_config(scn.estimator)
    return {"slip": {"enabled": True, "matcher": cfg.matcher, "alarm_max_sigma": cfg.alarm_max_sigma,
                     **dataclasses.asdict(cfg.slip_filter)},
            "alarm": dataclasses.asdict(cfg.alarm)}


def timeline_of_phases(phases: Mapping[str, Sequence[float]]) -> Timeline:
    """The onboard controller's phase intervals as a Timeline (a line counts when its whole rotation does)."""
    ref = phases.get("reference", [0.0, 0.0])
    mov = phases["moving"]
    return Timeline(ref[0], ref[1] - LRF_ROTATION_S + 1e-6, mov[0], mov[1] - LRF_ROTATION_S + 1e-6)
