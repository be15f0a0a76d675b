"""The AMU-3002A Lite on the CAN bus: silent until 0x050 01 01, then 0x041..0x043 at 50 Hz (simulated time).

Assumed (AMU.md): 50 Hz, 6-byte frames, order 0x041, 0x042, 0x043 in one cycle, output only after start.
"""

from __future__ import annotations

import math

from estimator.protocols.amu import AmuAccel, amu_from_attitude, encode_amu
from estimator.protocols.samples import AttitudeSample
from estimator.protocols.slcan import CanFrame
from firmware_sim.backends import AmuBackend
from firmware_sim.can.bus import CanBus
from firmware_sim.faults import CanFaults
from firmware_sim.periodic import PeriodicOutput

COMMAND_ID = 0x050
START = b"\x01\x01"
STOP = b"\x00\x00"
ANGLE_ID, RATE_ID, ACCEL_ID = 0x041, 0x042, 0x043
PERIOD_S = 0.02
"""50 Hz (assumed, the paper's figure)."""


def gravity_g(sample: AttitudeSample) -> tuple[float, float, float]:
    """Gravity in the sensor axes (forward, right, down; G) at the sample's attitude (assumed output)."""
    g_fwd = math.sin(sample.pitch_rad)
    g_right = -math.sin(sample.roll_rad) * math.cos(sample.pitch_rad)
    g_down = math.cos(sample.roll_rad) * math.cos(sample.pitch_rad)
    return g_fwd, g_right, g_down


def amu_frames(sample: AttitudeSample) -> list[CanFrame]:
    """The three frames of one cycle (AMU codec); accel = gravity in the sensor axes (assumed)."""
    angles, rates = amu_from_attitude(sample)
    return [encode_amu(angles, clip=True), encode_amu(rates, clip=True),
            encode_amu(AmuAccel(*gravity_g(sample)), clip=True)]


class AmuDevice:
    """The attitude sensor as a CAN node."""

    def __init__(self, bus: CanBus, backend: AmuBackend, faults: CanFaults | None = None,
                 period_s: float = PERIOD_S) -> None:
        self.bus = bus
        self.backend = backend
        self.output = PeriodicOutput(period_s, faults)
        self.cycles = 0
        bus.attach(self)

    @property
    def running(self) -> bool:
        """Whether the output is on (after a start command)."""
        return self.output.running

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """React to the start/stop command; ignore everything else."""
        if frame.arbitration_id != COMMAND_ID or frame.is_extended:
            return
        if frame.data == START:
            self.output.start(now_s)
        elif frame.data == STOP:
            self.output.stop()

    def tick(self, now_s: float) -> None:
        """Send every cycle due up to now_s."""
        for t in self.output.due(now_s):
            self.cycles += 1
            for frame in amu_frames(self.backend.attitude_at(t)):
                self.bus.send(frame, t, sender=self)

    def reboot(self) -> None:
        """Power cycle: output stops until the next start command."""
        self.output.stop()
