"""The bench's copy of the onboard's plan: which tilt status the onboard answers, with how many frames.

The onboard's controller (estimator.onboard.controller.SweepController) decides its tilt and wheel
commands from the tilt statuses' device time and angle only. A second controller of the same plan, fed
the statuses the bench's tilt driver puts on the bus, decides the same commands on the same statuses:
the HIL world then waits for them (bench/hil/lockstep.py) and they act at the tick after the status they
answer in every run, as in direct mode. The onboard is not changed: this is the bench knowing the plan
it gave the onboard, as a test rig knows the replies it expects.
"""

from __future__ import annotations

from estimator.onboard.config import PlanConfig
from estimator.onboard.controller import Drive, SweepController, TiltMove
from estimator.protocols.motors import TiltStatus


class ReplyShadow:
    """Predicts the onboard's command frames in answer to each tilt status (``ReplyGate``'s predict)."""

    def __init__(self, plan: PlanConfig, wheels: int) -> None:
        self.controller = SweepController(plan)
        self.controller.start()  # the gate asks from the onboard's first commands on
        self.wheels = int(wheels)

    def __call__(self, status: TiltStatus, t_s: float) -> int:
        """Frames the onboard sends on this status: one per tilt move, one per fitted wheel per drive."""
        if self.controller.done:
            return 0
        commands = self.controller.on_tilt(status.sample(t_s))
        return sum(1 if isinstance(c, TiltMove) else self.wheels if isinstance(c, Drive) else 0
                   for c in commands)
