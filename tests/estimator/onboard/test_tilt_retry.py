"""A tilt command lost on the bus is sent again once the tilt has stood for command_retry_s."""

from __future__ import annotations

import itertools
import math

from estimator.onboard.config import PlanConfig
from estimator.onboard.controller import SweepController, TiltMove
from estimator.protocols.samples import TiltSample

STATUS_S = 0.02


def _drive(ctrl: SweepController, angles_deg, t0_s: float = 0.0) -> list[tuple[float, TiltMove]]:
    """Feed tilt statuses every 20 ms; the tilt commands the controller sent, with their times."""
    sent = []
    for i, angle in enumerate(angles_deg):
        t = t0_s + i * STATUS_S
        sent += [(t, c) for c in ctrl.on_tilt(TiltSample(t, math.radians(angle))) if isinstance(c, TiltMove)]
    return sent


def test_a_lost_command_is_sent_again_after_the_retry_time_and_only_while_the_tilt_stands():
    ctrl = SweepController(PlanConfig())
    first = ctrl.start()[-1]
    assert isinstance(first, TiltMove)
    start = first.target_deg
    # the tilt reaches the start: the controller sends the reference sweep's command, which is lost
    sent = _drive(ctrl, [start] * 60)  # 1.2 s standing at the start angle
    assert [c.target_deg for _, c in sent][:1] == [ctrl.plan.reference_end_deg]
    retries = [t for t, c in sent[1:]]
    assert retries, "no retry while the tilt stood"
    assert abs(retries[0] - sent[0][0] - ctrl.plan.command_retry_s) < STATUS_S + 1e-9
    assert all(b - a >= ctrl.plan.command_retry_s - 1e-9 for a, b in itertools.pairwise(retries))
    assert ctrl.tilt_retries == len(retries)


def test_a_tilt_that_moves_is_never_sent_its_command_twice():
    ctrl = SweepController(PlanConfig())
    start = ctrl.start()[-1].target_deg
    sweep = [start - 7.0 * STATUS_S * i for i in range(200)]  # the sweep at 7 deg/s from the first status
    sent = _drive(ctrl, [start, *sweep])
    assert ctrl.tilt_retries == 0
    assert len(sent) == 1
