"""What a scenario sets of the onboard's estimator, and the onboard's phases as the Timeline it is judged on.

Both runners configure the onboard from these (scenarios.runners.onboard_plan writes its tables) and
the judging step (scenarios.judging.onboard_run) measures with the same settings.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from estimator.protocols.samples import LRF_ROTATION_S
from estimator.slip.travel import TravelConfig
from scenarios.format.schema import EstimatorConfig
from scenarios.format.timeline import Timeline


def travel_config(options: EstimatorConfig) -> TravelConfig:
    """The travel/slip stage's settings from the scenario's [estimator] options."""
    return TravelConfig(matcher=options.matcher, eq4_lines=options.eq4_lines,
                        average_standing=options.average_standing)


def timeline_of_phases(phases: Mapping[str, Sequence[float]]) -> Timeline:
    """The onboard controller's phase intervals as a Timeline (a line counts when its whole rotation does)."""
    ref = phases.get("reference", [0.0, 0.0])
    mov = phases["moving"]
    return Timeline(ref[0], ref[1] - LRF_ROTATION_S + 1e-6, mov[0], mov[1] - LRF_ROTATION_S + 1e-6)
