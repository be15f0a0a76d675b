"""The AMU-3002A Lite on the CAN bus: silent until 0x050 01 01, then 0x041..0x043 at 50 Hz (simulated time).

Assumed (AMU.md): 50 Hz, 6-byte frames, order 0x041, 0x042, 0x043 in one cycle, output only after start.
Each cycle goes out at its own device time (a ScheduledNode of the bus, firmware_sim/can/bus.py), its
attitude sampled at that time; a cycle that leaves a full period or more after its time is counted in
``frames_late``. Scheduled faults: firmware_sim/can/amu_faults.py.
"""

from __future__ import annotations

import math

from estimator.protocols.amu import AmuAccel, amu_from_attitude, encode_amu
from estimator.protocols.samples import AttitudeSample
from estimator.protocols.slcan import CanFrame
from firmware_sim.backends import AmuBackend
from firmware_sim.can.amu_faults import AmuFaults, offset_attitude
from firmware_sim.can.bus import CanBus
from firmware_sim.fault_plan import FaultPlan
from firmware_sim.faults import CanFaults
from firmware_sim.periodic import PeriodicOutput

COMMAND_ID = 0x050
START = b"\x01\x01"
STOP = b"\x00\x00"
ANGLE_ID, RATE_ID, ACCEL_ID = 0x041, 0x042, 0x043
PERIOD_S = 0.02
"""50 Hz (assumed, the paper's figure)."""
FRAMES_PER_CYCLE = 3


def gravity_g(sample: AttitudeSample) -> tuple[float, float, float]:
    """Gravity in the sensor axes (forward, right, down; G) at the sample's attitude (assumed output)."""
    g_fwd = math.sin(sample.pitch_rad)
    g_right = -math.sin(sample.roll_rad) * math.cos(sample.pitch_rad)
    g_down = math.cos(sample.roll_rad) * math.cos(sample.pitch_rad)
    return g_fwd, g_right, g_down


def amu_attitude_frames(sample: AttitudeSample, offset_deg: float = 0.0) -> list[CanFrame]:
    """The angle and rate frames of one cycle (AMU codec), the first two of ``amu_frames``.

    ``offset_deg`` shifts the reported roll and pitch only (a fault's bias or spike); the rates stay those
    of the true sample.
    """
    angles, rates = amu_from_attitude(sample)
    if offset_deg:
        angles = amu_from_attitude(offset_attitude(sample, offset_deg))[0]
    return [encode_amu(angles, clip=True), encode_amu(rates, clip=True)]


def amu_frames(sample: AttitudeSample, offset_deg: float = 0.0) -> list[CanFrame]:
    """The three frames of one cycle (AMU codec): angles, rates and accel = gravity in the sensor axes
    (assumed), which no offset shifts."""
    return [*amu_attitude_frames(sample, offset_deg), encode_amu(AmuAccel(*gravity_g(sample)), clip=True)]


class AmuDevice:
    """The attitude sensor as a CAN node."""

    def __init__(self, bus: CanBus, backend: AmuBackend, faults: CanFaults | None = None,
                 period_s: float = PERIOD_S, fault_plan: FaultPlan | None = None) -> None:
        self.bus = bus
        self.backend = backend
        self.output = PeriodicOutput(period_s, faults)
        self.fault_plan = fault_plan if fault_plan is not None else bus.fault_plan
        self.scheduled = AmuFaults(self.fault_plan, f"amu-can-{id(self)}", "frames", period_s)
        self.cycles = 0
        """Cycles since the last start after power-on (restarts at a reboot)."""
        self.reboots = 0
        self._last: list[CanFrame] | None = None
        bus.attach(self)

    @property
    def running(self) -> bool:
        """Whether the output is on (after a start command)."""
        return self.output.running

    @property
    def frames_late(self) -> int:
        """Frames that left a full period or more after their cycle's device time."""
        return self.output.cycles_late * FRAMES_PER_CYCLE

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """React to the start/stop command; ignore everything else."""
        if frame.arbitration_id != COMMAND_ID or frame.is_extended:
            return
        self._reboot_if_due(now_s)
        if frame.data == START:
            self.output.start(now_s)
        elif frame.data == STOP:
            self.output.stop()

    def tick(self, now_s: float) -> None:
        """A reboot while the output is off takes effect now (the bus sends the cycles, ``emit``)."""
        if not self.output.running:
            self._reboot_if_due(now_s)

    def next_due_s(self) -> float | None:
        """Device time of the next cycle (None while the output is off)."""
        return self.output.next_due_s()

    def emit(self, t_s: float, now_s: float) -> None:
        """Send the cycle of t_s (sampled at t_s) unless a fault or the CanFaults lose it."""
        if self._reboot_if_due(t_s) or self.output.take(t_s) is None:
            return
        self.output.late(t_s, now_s)
        if self.output.lost(t_s) or self.scheduled.silent(t_s, FRAMES_PER_CYCLE):
            return
        self.cycles += 1
        if self._last is not None and self.scheduled.stuck(t_s, FRAMES_PER_CYCLE):
            frames = self._last
        else:
            frames = amu_frames(self.backend.attitude_at(t_s), self.scheduled.offset_deg(t_s))
        self._last = frames
        for frame in frames:
            self.bus.send(frame, t_s, sender=self)

    def _reboot_if_due(self, t_s: float) -> bool:
        due = self.scheduled.reboots(t_s)
        for fault in due:
            if self.output.running:
                self.fault_plan.count(fault, "outputs_stopped")
            self.reboot()
        return bool(due)

    def reboot(self) -> None:
        """Power cycle: output stops until the next start command; the cycle counter restarts."""
        self.output.stop()
        self.cycles = 0
        self._last = None
        self.reboots += 1
