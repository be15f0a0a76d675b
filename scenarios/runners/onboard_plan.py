"""A scenario as the onboard program's configuration.

Both modes run the plan with the onboard's own controller (estimator.onboard.controller): HIL mode
writes these tables to the onboard TOML file of its subprocess, direct mode builds the same config
in-process. The travel/slip settings are the scenario format's (scenarios.format.onboard), and so is
the timeline a run is judged on: the controller's, read back from its phase intervals.
"""

from __future__ import annotations

import dataclasses

from estimator.onboard.config import EstimatorOptions
from scenarios.format.onboard import travel_config
from scenarios.format.schema import Scenario
from scenarios.format.timeline import SETTLE_MARGIN_S

DEFAULT_MAX_PLAN_S = 600.0
"""The onboard's own limit on a plan's length (estimator.onboard.config.PlanConfig.max_plan_s)."""
PLAN_MARGIN_S = 300.0
"""Time a plan longer than that limit is given past its moving part (reference sweep, moves, settling)."""


def plan_table(scn: Scenario) -> dict:
    """The onboard [plan] of a scenario: reference sweep, then the moving tilt plan and the drive."""
    t = scn.tilt
    table = {"reference": t.reference == "sweep", "moving": t.plan, "start_deg": t.start_deg,
             "end_deg": t.end_deg, "rate_deg_s": t.rate_deg_s, "speed_m_s": scn.rover.speed_m_s,
             "stops": [list(s) for s in scn.rover.stops], "moving_s": scn.duration_s,
             "settle_s": SETTLE_MARGIN_S}
    if scn.duration_s + PLAN_MARGIN_S > DEFAULT_MAX_PLAN_S:  # a long drive (the soak's hour)
        table["max_plan_s"] = scn.duration_s + PLAN_MARGIN_S
    return table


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
