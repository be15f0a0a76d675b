"""An emulated Lawicel (SLCAN) USB-CAN adapter: commands on a serial line, frames to and from a CanBus.

Frames to the host carry, with timestamps on (``Z1``), the adapter's 16-bit millisecond stamp of the
frame's bus time (0..59999, Lawicel), i.e. each periodic frame's own device time. A frame the host's
side cannot take (the port's buffer or the adapter's FIFO full: its write returns False) is lost and
counted (``frames_lost``) and latches the RX-FIFO-full status flag until the host reads ``F``.

Scheduled faults (firmware_sim/fault_plan.py): ``can.bus_off``: the controller is off the bus for
duration_s: no frame reaches the host (``frames_silenced``), none of the host's reaches the bus
(``host_frames_silenced``; each is still acknowledged ``z``, queued in a transmit buffer that never gets
out) and ``F`` answers error warning + error passive + bus error (``FA4``: Lawicel has no bus-off bit;
they are the SJA1000 flags raised on the way to bus-off), latched until the first read after the fault;
``can.error_passive``: frames pass both ways and ``F`` answers error warning + error passive (``F24``).
"""

from __future__ import annotations

from collections.abc import Callable

from estimator.errors import ProtocolError
from estimator.protocols.slcan import (
    BEL,
    CR,
    MAX_LINE,
    CanFrame,
    SlcanCommand,
    SlcanRejected,
    SlcanReply,
    decode_command,
    decode_frame,
    encode_frame,
)
from firmware_sim.can.bus import CanBus
from firmware_sim.fault_plan import FaultPlan, ScheduledFault

SJA1000_CLOCK_HZ = 8_000_000
"""CAN clock of the adapter's SJA1000 (16 MHz crystal / 2), against which ``sxxyy`` BTR values count."""
FLAG_RX_FIFO_FULL = 0x01
FLAG_ERROR_WARNING = 0x04
FLAG_ERROR_PASSIVE = 0x20
FLAG_BUS_ERROR = 0x80
"""Status flag bits of the ``F`` answer (Lawicel): receive FIFO full (a frame lost), error warning (EI),
error passive (EPI) and bus error (BEI)."""
FLAGS_ERROR_PASSIVE = FLAG_ERROR_WARNING | FLAG_ERROR_PASSIVE
FLAGS_BUS_OFF = FLAG_ERROR_WARNING | FLAG_ERROR_PASSIVE | FLAG_BUS_ERROR

VERSION = "1013"
"""Answer to V (hardware 10, software 13)."""
SW_VERSION = "1013"
SERIAL_NUMBER = "RB01"


class HostLines:
    """The adapter's command reader: lines ended by CR, LF or CRLF; a line longer than MAX_LINE is refused.

    Real adapters take CR (the Lawicel document, python-can), and terminal users send LF or CRLF; the
    LF of a CRLF pair ends nothing. Every complete line becomes a frame, a command, or a rejection
    (answered BEL), so every bad line gets its BEL, however long it was; the buffer stays bounded.
    """

    def __init__(self, max_line: int = MAX_LINE) -> None:
        self.max_line = max_line
        self._buf = bytearray()
        self._too_long = False
        self._after_cr = False
        self.rejected = 0

    def feed(self, data: bytes) -> list[CanFrame | SlcanCommand | SlcanRejected]:
        """The items completed by ``data``."""
        out: list[CanFrame | SlcanCommand | SlcanRejected] = []
        for byte in data:
            if byte == 0x0A and self._after_cr:
                self._after_cr = False
                continue
            self._after_cr = byte == 0x0D
            if byte in (0x0D, 0x0A):
                out.append(self._line())
            elif len(self._buf) >= self.max_line:
                self._too_long = True
            else:
                self._buf.append(byte)
        return out

    def _line(self) -> CanFrame | SlcanCommand | SlcanRejected:
        line, too_long = bytes(self._buf), self._too_long
        self._buf.clear()
        self._too_long = False
        if too_long:
            self.rejected += 1
            return SlcanRejected(line, f"line longer than {self.max_line} characters")
        try:
            return decode_frame(line) if line[:1] in (b"t", b"T", b"r", b"R") else decode_command(line)
        except ProtocolError as exc:
            self.rejected += 1
            return SlcanRejected(line, str(exc))


def btr_bitrate(btr: str) -> float:
    """The bit rate that SJA1000 bus timing registers BTR0 BTR1 (``sxxyy``, four hex digits) set."""
    btr0, btr1 = int(btr[:2], 16), int(btr[2:], 16)
    brp, tseg1, tseg2 = (btr0 & 0x3F) + 1, (btr1 & 0x0F) + 1, ((btr1 >> 4) & 0x07) + 1
    return SJA1000_CLOCK_HZ / (brp * (1 + tseg1 + tseg2))


class SlcanAdapter:
    """The adapter on its serial line: one session (a serial port has no connections), one bus node."""

    def __init__(self, bus: CanBus, require_bitrate: bool = True,
                 fault_plan: FaultPlan | None = None) -> None:
        self.bus = bus
        self.require_bitrate = require_bitrate
        self.fault_plan = fault_plan if fault_plan is not None else bus.fault_plan
        self._write: Callable[[bytes], object] = lambda data: None
        self._deframer = HostLines()
        self.bitrate: float | None = None
        """Set by ``Sn`` or ``sxxyy``; with require_bitrate False, None means the bus's own rate."""
        self.is_open = False
        self.listen_only = False
        self.timestamps = False
        self.now_s = 0.0
        self.rejected = 0
        self.sent_to_host = 0
        self.frames_lost = 0
        """Frames to the host that its side could not take (port buffer or FIFO full)."""
        self._latched = 0
        bus.attach(self)

    # serial side
    def connect(self, write: Callable[[bytes], object]) -> SlcanAdapter:
        """SessionFactory of the adapter's port."""
        self._write = write
        return self

    def close(self) -> None:
        """The port closed."""
        self._write = lambda data: None

    def power_cycle(self) -> None:
        """Unplugged from USB (its power gone) and plugged back: the channel closed, no bit rate set, no
        listen-only mode or timestamps, a half-read command forgotten; the host must send S and O again."""
        with self.bus.lock:
            self.is_open = self.listen_only = self.timestamps = False
            self.bitrate = None
            self._deframer = HostLines()
            self._latched = 0

    def feed(self, data: bytes) -> None:
        """Bytes from the host."""
        with self.bus.lock:
            for item in self._deframer.feed(data):
                self._handle(item)

    def _handle(self, item: CanFrame | SlcanReply | SlcanCommand | SlcanRejected) -> None:
        if isinstance(item, SlcanRejected):
            self.rejected += 1
            self._write(BEL)
        elif isinstance(item, CanFrame):
            self._transmit(item)
        elif isinstance(item, SlcanCommand):
            self._command(item)

    @property
    def on_bus(self) -> bool:
        """Open at the bus's own bit rate: frames go both ways (at another rate only bit errors do)."""
        rate = self.bus.bitrate if self.bitrate is None else self.bitrate
        return self.is_open and abs(rate - self.bus.bitrate) < 1.0

    def _transmit(self, frame: CanFrame) -> None:
        if not self.is_open or self.listen_only:
            self._write(BEL)
            return
        self._write(b"Z\r" if frame.is_extended else b"z\r")  # queued; at a wrong bit rate it never gets out
        bus_off = self._fault("bus_off", self.now_s)
        if bus_off is not None:
            self.fault_plan.count(bus_off, "host_frames_silenced")
        elif self.on_bus:
            self.bus.send(frame, self.now_s, sender=self)

    def _command(self, cmd: SlcanCommand) -> None:
        handler = _HANDLERS.get(cmd.code)
        reply = handler(self, cmd) if handler is not None else BEL
        self._write(reply)

    def _noop(self, cmd: SlcanCommand) -> bytes:
        return CR

    def _set_bitrate(self, cmd: SlcanCommand) -> bytes:
        if self.is_open:
            return BEL
        self.bitrate = cmd.bitrate()
        return CR

    def _set_btr(self, cmd: SlcanCommand) -> bytes:
        if self.is_open:
            return BEL
        self.bitrate = btr_bitrate(cmd.arg)
        return CR

    def _open(self, listen_only: bool) -> bytes:
        if self.is_open or (self.require_bitrate and self.bitrate is None):
            return BEL
        self.is_open, self.listen_only = True, listen_only
        return CR

    def _open_normal(self, cmd: SlcanCommand) -> bytes:
        return self._open(False)

    def _open_listen(self, cmd: SlcanCommand) -> bytes:
        return self._open(True)

    def _close_channel(self, cmd: SlcanCommand) -> bytes:
        if not self.is_open:
            return BEL
        self.is_open = False
        return CR

    def _version(self, cmd: SlcanCommand) -> bytes:
        return f"V{VERSION}".encode() + CR

    def _sw_version(self, cmd: SlcanCommand) -> bytes:
        return f"v{SW_VERSION}".encode() + CR

    def _serial_number(self, cmd: SlcanCommand) -> bytes:
        return f"N{SERIAL_NUMBER}".encode() + CR

    def _flags(self, cmd: SlcanCommand) -> bytes:
        """The status flags now, with those latched since the last read (a read clears the latch)."""
        if not self.is_open:
            return BEL
        flags = 0 if self.on_bus else FLAG_BUS_ERROR | FLAG_ERROR_PASSIVE
        for kind, state in (("bus_off", FLAGS_BUS_OFF), ("error_passive", FLAGS_ERROR_PASSIVE)):
            fault = self._fault(kind, self.now_s)
            if fault is not None:
                flags |= state
                self.fault_plan.count(fault, "status_reads")
        flags, self._latched = flags | self._latched, 0
        return f"F{flags:02X}".encode() + CR

    def _fault(self, kind: str, t_s: float) -> ScheduledFault | None:
        return self.fault_plan.active_at("can", kind, t_s) if self.fault_plan else None

    def _set_timestamps(self, cmd: SlcanCommand) -> bytes:
        if self.is_open:
            return BEL
        self.timestamps = cmd.arg == "1"
        return CR

    # bus side
    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """A frame on the bus goes to the host while the channel is open at the bus's bit rate."""
        if not self.on_bus:
            return
        bus_off = self._fault("bus_off", now_s)
        if bus_off is not None:
            self.fault_plan.count(bus_off, "frames_silenced")
            return
        line = encode_frame(frame)
        if self.timestamps:
            line = line[:-1] + f"{round(now_s * 1000) % 60000:04X}".encode() + CR
        if self._write(line) is False:  # the host's side is full: the frame is lost, the flag latched
            self.frames_lost += 1
            self._latched |= FLAG_RX_FIFO_FULL
            return
        self.sent_to_host += 1

    def tick(self, now_s: float) -> None:
        """Remember the simulated time (stamps host frames put on the bus); latch a bus-off's flags."""
        self.now_s = now_s
        if self._fault("bus_off", now_s) is not None:
            self._latched |= FLAGS_BUS_OFF  # the first read after the fault still tells of it


_HANDLERS: dict[str, Callable[[SlcanAdapter, SlcanCommand], bytes]] = {
    "": SlcanAdapter._noop, "S": SlcanAdapter._set_bitrate, "s": SlcanAdapter._set_btr,
    "O": SlcanAdapter._open_normal, "L": SlcanAdapter._open_listen, "C": SlcanAdapter._close_channel,
    "V": SlcanAdapter._version, "v": SlcanAdapter._sw_version, "N": SlcanAdapter._serial_number,
    "F": SlcanAdapter._flags, "Z": SlcanAdapter._set_timestamps,
}
"""Lawicel command letter -> handler (answers CR, BEL or a text line)."""
