"""What the scheduled AMU faults do to one output of the sensor (its CAN frames or its text line).

Asked once per output cycle at the cycle's device time: ``amu.reboot`` (one-shot: the output stops until
the next start command, its cycle counter restarts), ``amu.silent`` (the cycle is not sent), ``amu.stuck``
(the last cycle sent before it is repeated), ``amu.bias`` (roll and pitch off by bias_deg) and
``amu.spike`` (roll and pitch jump by spike_deg: in the one cycle at or just after start_s, or in each
cycle of duration_s that the rate draws). Bias and spike change the attitude angles only: the
accelerometers and the rates measure the true motion. Every effect is counted on its fault
(``{unit}_silenced``, ``_stuck``, ``_biased``, ``_spiked``; ``outputs_stopped``).
"""

from __future__ import annotations

import dataclasses
import math

from estimator.protocols.samples import AttitudeSample
from firmware_sim.fault_plan import FaultPlan, ScheduledFault


class AmuFaults:
    """The AMU faults of one output (``consumer``: its name for the plan's one-shot onsets)."""

    def __init__(self, plan: FaultPlan, consumer: str, unit: str, period_s: float) -> None:
        self.plan = plan
        self.consumer = consumer
        self.unit = unit
        self.period_s = period_s

    def reboots(self, t_s: float) -> list[ScheduledFault]:
        """The reboots begun by t_s not yet applied to this output."""
        if not self.plan:
            return []
        return self.plan.onsets(self.consumer, "amu", "reboot", t_s)

    def _active(self, kind: str, t_s: float, effect: str, n: int) -> bool:
        fault = self.plan.active_at("amu", kind, t_s) if self.plan else None
        if fault is None:
            return False
        self.plan.count(fault, f"{self.unit}_{effect}", n)
        return True

    def silent(self, t_s: float, n: int = 1) -> bool:
        """True (counted) when the cycle of t_s is silenced."""
        return self._active("silent", t_s, "silenced", n)

    def stuck(self, t_s: float, n: int = 1) -> bool:
        """True (counted) when the cycle of t_s repeats the last one sent."""
        return self._active("stuck", t_s, "stuck", n)

    def offset_deg(self, t_s: float) -> float:
        """The roll and pitch offset of the cycle of t_s: every bias acting, plus every spike that hits it."""
        if not self.plan:
            return 0.0
        offset = 0.0
        for fault in self.plan.active("amu", ("bias",), t_s):
            offset += float(fault.event.bias_deg or 0.0)
            self.plan.count(fault, f"{self.unit}_biased")
        for fault in self._spikes(t_s):
            offset += float(fault.event.spike_deg or 0.0)
            self.plan.count(fault, f"{self.unit}_spiked")
        return offset

    def _spikes(self, t_s: float) -> list[ScheduledFault]:
        hits = [f for f in self.plan.active("amu", ("spike",), t_s) if self.plan.hit(f, t_s)]
        for fault in self.plan.onsets(self.consumer + ":spike", "amu", "spike", t_s):
            if fault.event.instant and t_s < fault.begin_s + self.period_s:
                hits.append(fault)  # the one cycle at or just after the instant (none if the output was off)
        return hits


def offset_attitude(sample: AttitudeSample, offset_deg: float) -> AttitudeSample:
    """The sample with roll and pitch off by offset_deg (rates and yaw unchanged)."""
    if offset_deg == 0.0:
        return sample
    delta = math.radians(offset_deg)
    return dataclasses.replace(sample, roll_rad=sample.roll_rad + delta, pitch_rad=sample.pitch_rad + delta)
