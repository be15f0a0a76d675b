"""The LRF's scheduled faults (firmware_sim/fault_plan.py, target ``lrf``) as the sensor applies them.

When a scan is in a fault's window: by its device time ``t_s`` (step 0, the time its timestamp
carries) for every per-scan kind; by the time it is complete and would be sent (``t_s`` plus one
rotation) for ``silent``, which is about what leaves the sensor when. Rate kinds draw once per scan
with ``plan.hit(fault, t_s)``; ``no_echo`` draws its steps from a generator seeded by
``plan.draw(fault, t_s, "no_echo")``: the same seed gives the same scans and steps.

- measurement kinds change what the sensor measures (every reply carrying the scan, GD or stream):
  ``stuck_mirror`` (the first scan in the window repeated, timestamps advancing), ``range_bias``
  (every range >= DMIN plus bias_mm, at least DMIN; error codes kept), ``no_echo`` (a step at the
  rate reads the no-echo code 1, "no object in range" of the SCIP 2.0 error table);
- wire kinds change what one streamed scan puts on the wire: ``unstable`` (the 0M answer instead),
  ``drop`` (nothing), ``bitflip`` (one data bit), ``truncate`` (cut inside its data), ``duplicate``
  (the same bytes twice);
- ``silent`` and a ``reboot``'s boot time: nothing is sent and no command is heard.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from estimator.protocols.samples import LRF_NO_ECHO_MM, ScanLine
from estimator.protocols.scip import GdCommand, MdCommand
from firmware_sim.fault_plan import FaultPlan, ScheduledFault
from firmware_sim.scip.data import full_line
from firmware_sim.scip.wire_faults import flip_data_bit, truncate_in_data

TARGET = "lrf"
CONSUMER = "lrf.sensor"
"""The sensor's name for the plan's one-shot onsets (reboots)."""
MEASUREMENT_KINDS = ("stuck_mirror", "range_bias", "no_echo")


@dataclass
class Measured:
    """A scan as the faulty sensor measured it, and which faults touched it."""

    line: ScanLine
    repeated: ScheduledFault | None = None
    """stuck_mirror: the ranges are another scan's."""
    biased: ScheduledFault | None = None
    no_echo: ScheduledFault | None = None
    no_echo_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Per step of the full line: it read a range before and reads the no-echo code now."""


class LrfFaults:
    """The sensor's view of the plan: what is active for a scan or a moment, and what it does."""

    def __init__(self, plan: FaultPlan, dmin_mm: int, boot_s: float) -> None:
        self.plan = plan
        self.dmin_mm = int(dmin_mm)
        self.boot_s = float(boot_s)
        self._frozen: dict[int, tuple[float, np.ndarray]] = {}
        """stuck_mirror: by fault, the time and ranges of the scan it repeats (the first in its window)."""
        self._last: tuple[float, Measured] | None = None

    # quiet times
    def silent(self, t_s: float) -> ScheduledFault | None:
        """The silent fault acting at t_s, or None."""
        return self.plan.active_at(TARGET, "silent", t_s)

    def booting(self, t_s: float) -> bool:
        """True from a scheduled reboot's time until boot_s later (the sensor hears and sends nothing)."""
        return any(f.event.target == TARGET and f.event.kind == "reboot"
                   and f.begin_s <= t_s < f.begin_s + self.boot_s for f in list(self.plan.faults))

    def quiet(self, t_s: float) -> bool:
        """Nothing leaves the sensor and no command is heard at t_s (silent or booting)."""
        return self.silent(t_s) is not None or self.booting(t_s)

    def reboots_due(self, t_s: float) -> list[ScheduledFault]:
        """Scheduled reboots begun by t_s not applied yet, oldest first (each given once)."""
        return sorted(self.plan.onsets(CONSUMER, TARGET, "reboot", t_s), key=lambda f: f.begin_s)

    # measurement
    def measure(self, scan: ScanLine) -> Measured:
        """The scan with the measurement faults of its time applied (the same object while unchanged)."""
        last = self._last
        if last is not None and last[0] == scan.t_s:
            return last[1]
        active = self.plan.active(TARGET, MEASUREMENT_KINDS, scan.t_s)
        measured = self._measure(scan, active) if active else Measured(scan)
        self._last = (scan.t_s, measured)
        return measured

    def _measure(self, scan: ScanLine, active: list[ScheduledFault]) -> Measured:
        ranges = full_line(scan)
        out = Measured(scan)
        for fault in active:
            kind = fault.event.kind
            if kind == "stuck_mirror":
                frozen_s, frozen = self._frozen.setdefault(fault.index, (scan.t_s, ranges.copy()))
                if frozen_s != scan.t_s:
                    out.repeated = fault
                ranges = frozen.copy()
            elif kind == "range_bias":
                bias = round(fault.event.bias_mm or 0.0)
                valid = ranges >= self.dmin_mm
                ranges = np.where(valid, np.maximum(ranges + bias, self.dmin_mm), ranges)
                out.biased = fault
            else:
                rng = np.random.default_rng(int(self.plan.draw(fault, scan.t_s, "no_echo") * 2**53))
                hit = rng.random(len(ranges)) < (fault.event.rate or 0.0)
                out.no_echo_steps = hit & (ranges != LRF_NO_ECHO_MM)
                ranges = np.where(hit, LRF_NO_ECHO_MM, ranges)
                out.no_echo = fault
        out.line = ScanLine(t_s=scan.t_s, ranges_mm=ranges)
        return out

    def count_measured(self, measured: Measured, command: GdCommand | MdCommand) -> None:
        """Count what the measurement faults did to one reply carrying the scan (its step range)."""
        plan = self.plan
        if measured.repeated is not None:
            plan.count(measured.repeated, "scans_repeated")
        if measured.biased is not None:
            plan.count(measured.biased, "scans_biased")
        if measured.no_echo is not None:
            steps = int(measured.no_echo_steps[command.start : command.end + 1].sum())
            if steps:
                plan.count(measured.no_echo, "scans_no_echo")
                plan.count(measured.no_echo, "steps_no_echo", steps)

    # the wire
    def _hit(self, kind: str, t_s: float) -> ScheduledFault | None:
        fault = self.plan.active_at(TARGET, kind, t_s)
        return fault if fault is not None and self.plan.hit(fault, t_s) else None

    def on_wire(self, t_s: float, reply: bytes, unstable: bytes) -> list[bytes]:
        """What the host gets for the streamed scan measured at t_s: nothing, one reply, or the same twice.

        ``unstable`` is the 0M answer the sensor gives instead of the scan. The kinds act in this order:
        unstable, drop, bitflip, truncate (these two on scan data only), duplicate.
        """
        plan = self.plan
        if (fault := self._hit("unstable", t_s)) is not None:
            plan.count(fault, "scans_unstable")
            reply = unstable
        if (fault := self._hit("drop", t_s)) is not None:
            plan.count(fault, "scans_dropped")
            return []
        if reply is not unstable:
            if (fault := self._hit("bitflip", t_s)) is not None:
                plan.count(fault, "scans_bitflipped")
                reply = flip_data_bit(reply, plan.draw(fault, t_s, "char"), plan.draw(fault, t_s, "bit"))
            if (fault := self._hit("truncate", t_s)) is not None:
                plan.count(fault, "scans_truncated")
                reply = truncate_in_data(reply, plan.draw(fault, t_s, "cut"))
        if (fault := self._hit("duplicate", t_s)) is not None:
            plan.count(fault, "scans_duplicated")
            return [reply, reply]
        return [reply]
