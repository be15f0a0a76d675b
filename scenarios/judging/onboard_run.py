"""The judging step of a run, one for both modes: what the onboard produced against the simulator's truth.

Direct mode gives the in-process app's output (estimator.onboard.results.OnboardOutput, from memory),
HIL mode the same read back from the onboard's output folder. The run is judged on the onboard
controller's own phases (its summary), with the map metrics (scenarios.judging.judge), the onboard's
counters, and the slip metrics (scenarios.judging.slip_metrics) when the scenario runs the slip stage.
The lines are passed over a few times, never all held (a HIL run's are read back a shard at a time).
"""

from __future__ import annotations

import numpy as np

from bench.truth import TruthLog
from estimator.errors import RoverError
from estimator.onboard.results import OnboardOutput
from scenarios.format.onboard import timeline_of_phases, travel_config
from scenarios.format.schema import Scenario
from scenarios.judging.judge import Judged, judge, lines_in_phase
from scenarios.judging.onboard_lines import AllLines
from scenarios.judging.slip_metrics import slip_metrics


def judge_onboard(scn: Scenario, output: OnboardOutput, truth: TruthLog) -> Judged:
    """Every metric of a run and the arrays worth saving."""
    summary = output.summary
    tl = timeline_of_phases(summary["phases"])
    lrf_t = np.asarray(truth.channel("lrf", keys=["t"])["t"], dtype=float)
    judged = judge(AllLines(output), truth, tl, lines_emitted_moving=lines_in_phase(lrf_t, tl),
                   average_standing=scn.estimator.average_standing)
    metrics, arrays = dict(judged.metrics), dict(judged.arrays)
    metrics.update(onboard_lines_lost=summary["lines_lost"], onboard_device_errors=summary["device_errors"],
                   onboard_stopped_by=summary["stopped_by"])
    if scn.estimator.slip:
        if output.records is None:
            raise RoverError(f"{scn.name}: the onboard left no travel records, though the scenario runs "
                             "its slip stage")
        extra, slip_arrays = slip_metrics(output.records, truth.channel("rover"), tl,
                                          travel_config(scn.estimator))
        metrics.update(extra)
        arrays.update(slip_arrays)
    return Judged(metrics, arrays)
