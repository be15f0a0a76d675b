"""The AMU's serial text output on a port of its own: one ten-field line (AMU-1802 style) per sample.

Like the CAN version (firmware_sim/can/amu.py) it is silent until started and samples the backend at
50 Hz of simulated time, each line at its own cycle time; the same faults apply (a lost sample, silence
from a time on) and the scheduled AMU faults (firmware_sim/can/amu_faults.py: silent, reboot, stuck,
bias, spike; counted as ``lines_silenced``...). Commands are
SLCAN-formed frames ended by CR or LF, as the public AMU-1802 driver writes them: ``t0502`` + ``0707``
(its "float text output" mode) or ``0101`` (the CAN start) starts the output, ``0000`` stops it;
any other line is ignored. The line leaves at the port's baud rate (firmware_sim/serial_line.py).
"""

from __future__ import annotations

from collections.abc import Callable

from estimator.errors import ProtocolError
from estimator.protocols.amu import ASSUMPTIONS, AmuTextSample, amu_from_attitude, encode_text_line
from estimator.protocols.samples import AttitudeSample
from estimator.protocols.slcan import decode_frame
from firmware_sim.backends import AmuBackend
from firmware_sim.can.amu import COMMAND_ID, PERIOD_S, gravity_g
from firmware_sim.can.amu_faults import AmuFaults, offset_attitude
from firmware_sim.fault_plan import FaultPlan
from firmware_sim.faults import CanFaults
from firmware_sim.periodic import PeriodicOutput

TEXT_BAUD = ASSUMPTIONS["text_baud"].integer()
"""The text port's baud rate (assumed; the ten-field line at 50 Hz needs about 40 kbit/s)."""
START_DATA = (b"\x07\x07", b"\x01\x01")
STOP_DATA = b"\x00\x00"
_MAX_COMMAND = 64


def text_sample(sample: AttitudeSample, offset_deg: float = 0.0) -> AmuTextSample:
    """The text line's values (sensor axes, deg, deg/s, G) of one attitude sample (roll, pitch + offset)."""
    angles, _ = amu_from_attitude(offset_attitude(sample, offset_deg))
    _, rates = amu_from_attitude(sample)
    ax, ay, az = gravity_g(sample)
    return AmuTextSample(angles.roll_deg, angles.pitch_deg, angles.yaw_deg, rates.roll_dps, rates.pitch_dps,
                         rates.yaw_dps, ax, ay, az, 0)


class AmuTextDevice:
    """The attitude sensor on a serial line: a port session (feed/close) ticked with simulated time."""

    def __init__(self, backend: AmuBackend, faults: CanFaults | None = None,
                 period_s: float = PERIOD_S, fault_plan: FaultPlan | None = None) -> None:
        self.backend = backend
        self.output = PeriodicOutput(period_s, faults)
        self.fault_plan = fault_plan if fault_plan is not None else FaultPlan()
        self.scheduled = AmuFaults(self.fault_plan, f"amu-text-{id(self)}", "lines", period_s)
        self._last: bytes | None = None
        self._write: Callable[[bytes], None] = lambda data: None
        self._buf = bytearray()
        self.lines_sent = 0

    @property
    def running(self) -> bool:
        """Whether the output is on (after a start command)."""
        return self.output.running

    def connect(self, write: Callable[[bytes], None]) -> AmuTextDevice:
        """SessionFactory of the text port."""
        self._write = write
        return self

    def close(self) -> None:
        """The port closed (a serial device keeps running; its bytes go nowhere)."""
        self._write = lambda data: None

    def feed(self, data: bytes) -> None:
        """Bytes from the host: start/stop command lines."""
        for byte in data:
            if byte in (0x0D, 0x0A):
                self._command(bytes(self._buf))
                self._buf.clear()
            elif len(self._buf) < _MAX_COMMAND:
                self._buf.append(byte)

    def _command(self, line: bytes) -> None:
        if not line.startswith(b"t"):
            return
        try:
            frame = decode_frame(line)
        except ProtocolError:
            return
        if frame.arbitration_id != COMMAND_ID:
            return
        now_s = self.backend.now_s()
        self._reboot_if_due(now_s)
        if frame.data in START_DATA:
            self.output.start(now_s)
        elif frame.data == STOP_DATA:
            self.output.stop()

    def tick(self, now_s: float) -> None:
        """Send every line due up to now_s, each sampled at its own cycle time."""
        if not self.output.running:
            self._reboot_if_due(now_s)
        while (t := self.output.next_due_s()) is not None and t <= now_s + 1e-9:
            if self._reboot_if_due(t):
                break
            self.output.take(t)
            self.output.late(t, now_s)
            if self.output.lost(t) or self.scheduled.silent(t):
                continue
            if self._last is not None and self.scheduled.stuck(t):
                line = self._last
            else:
                sample = self.backend.attitude_at(t)
                line = encode_text_line(text_sample(sample, self.scheduled.offset_deg(t)))
            self._last = line
            self.lines_sent += 1
            self._write(line)

    @property
    def lines_late(self) -> int:
        """Lines that left a full period or more after their cycle's device time."""
        return self.output.cycles_late

    def _reboot_if_due(self, t_s: float) -> bool:
        due = self.scheduled.reboots(t_s)
        for fault in due:
            if self.output.running:
                self.fault_plan.count(fault, "outputs_stopped")
            self.output.stop()
            self._last = None
        return bool(due)
