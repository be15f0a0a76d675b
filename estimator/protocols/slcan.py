"""SLCAN (Lawicel CANUSB) text protocol: CAN frames, adapter commands and replies, and a deframer.

Compatible with python-can's ``slcan`` bus: it writes ``t/T/r/R`` frames with upper-case hex and
commands ``S0..S8``, ``O``, ``L``, ``C``, ``V``, ``N`` each ended by CR (and an empty line after a
bit-rate change); it reads lines ended by CR (ok) or BEL (error).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols.deframing import DeframerStats, LineSplitter

CR = b"\r"
BEL = b"\x07"
MAX_LINE = 32
"""Longest SLCAN line: ``T`` + 8 id + 1 dlc + 16 data + 4 timestamp digits = 30."""
BITRATES = {0: 10_000, 1: 20_000, 2: 50_000, 3: 100_000, 4: 125_000, 5: 250_000, 6: 500_000, 7: 800_000,
            8: 1_000_000}
"""Lawicel ``Sn`` codes and their CAN bit rates."""
COMMAND_CODES = {"S": "bit rate", "s": "BTR registers", "O": "open", "L": "open listen-only", "C": "close",
                 "V": "version", "v": "software version", "N": "serial number", "F": "status flags",
                 "Z": "timestamps on/off", "": "empty line (no-op)"}
"""Host-to-adapter commands the codec knows."""
_FRAME_KINDS = {"t": (False, False), "T": (True, False), "r": (False, True), "R": (True, True)}


@dataclass(frozen=True)
class CanFrame:
    """One classic CAN frame; ``dlc`` defaults to ``len(data)`` (a remote frame has no data, only a dlc)."""

    arbitration_id: int
    data: bytes = b""
    is_extended: bool = False
    is_remote: bool = False
    dlc: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", bytes(self.data))
        limit = 0x1FFFFFFF if self.is_extended else 0x7FF
        if not 0 <= self.arbitration_id <= limit:
            raise ConfigError(f"arbitration_id=0x{self.arbitration_id:X}: allowed 0..0x{limit:X}")
        if len(self.data) > 8:
            raise ConfigError(f"data has {len(self.data)} bytes: allowed 0..8")
        dlc = len(self.data) if self.dlc is None else self.dlc
        object.__setattr__(self, "dlc", dlc)
        if self.is_remote and self.data:
            raise ConfigError("data: a remote frame carries none")
        if not 0 <= dlc <= 8 or (not self.is_remote and dlc != len(self.data)):
            raise ConfigError(f"dlc={dlc}: allowed len(data)={len(self.data)}, 0..8 if remote")


@dataclass(frozen=True)
class SlcanCommand:
    """A host-to-adapter command: one code letter (see COMMAND_CODES) and its argument text."""

    code: str
    arg: str = ""

    def __post_init__(self) -> None:
        if self.code not in COMMAND_CODES:
            raise ConfigError(f"code={self.code!r}: allowed {sorted(COMMAND_CODES)}")
        ok = {"S": self.arg in {str(k) for k in BITRATES}, "s": _is_hex(self.arg, 4),
              "Z": self.arg in ("0", "1")}
        if not ok.get(self.code, self.arg == ""):
            raise ConfigError(f"arg={self.arg!r} is not valid for SLCAN command {self.code!r}")

    def bitrate(self) -> int:
        """CAN bit rate of an ``Sn`` command."""
        if self.code != "S":
            raise ConfigError(f"command {self.code!r} sets no bit rate")
        return BITRATES[int(self.arg)]


ReplyKind = Literal["ok", "error", "ack", "version", "sw_version", "serial", "flags"]
_REPLY_PREFIX: dict[str, ReplyKind] = {"V": "version", "v": "sw_version", "N": "serial", "F": "flags"}


@dataclass(frozen=True)
class SlcanReply:
    """An adapter-to-host reply that is not a received frame: CR, BEL, ``z``/``Z`` acks, V/v/N/F answers."""

    kind: ReplyKind
    text: str = ""

    def encode(self) -> bytes:
        """The reply on the wire."""
        if self.kind == "error":
            return BEL
        prefix = {v: k for k, v in _REPLY_PREFIX.items()}.get(self.kind, "")
        return (prefix + self.text).encode("ascii") + CR


OK = SlcanReply("ok")
ERROR = SlcanReply("error")


@dataclass(frozen=True)
class SlcanRejected:
    """Adapter side: a complete line that is no valid frame or command (the adapter answers BEL)."""

    raw: bytes
    reason: str


def encode_frame(frame: CanFrame) -> bytes:
    """``t/T/r/R`` line with CR, upper-case hex as python-can writes it."""
    letter = ("R" if frame.is_extended else "r") if frame.is_remote else ("T" if frame.is_extended else "t")
    ident = f"{frame.arbitration_id:08X}" if frame.is_extended else f"{frame.arbitration_id:03X}"
    return f"{letter}{ident}{frame.dlc:d}{frame.data.hex().upper()}".encode("ascii") + CR


def decode_frame(line: bytes) -> CanFrame:
    """Decode a ``t/T/r/R`` line (CR optional; a trailing 4-digit timestamp is ignored)."""
    text = line.rstrip(b"\r").decode("ascii", "replace")
    if not text or text[0] not in _FRAME_KINDS:
        raise ProtocolError(f"not an SLCAN frame: {line!r}", raw=line)
    extended, remote = _FRAME_KINDS[text[0]]
    n_id = 8 if extended else 3
    ident, dlc_text = text[1 : 1 + n_id], text[1 + n_id : 2 + n_id]
    if not _is_hex(ident, n_id) or not dlc_text.isdigit() or int(dlc_text) > 8:
        raise ProtocolError(f"bad SLCAN id or length in {line!r}", raw=line)
    dlc = int(dlc_text)
    body = text[2 + n_id :]
    n_data = 0 if remote else 2 * dlc
    if len(body) not in (n_data, n_data + 4) or not _is_hex(body, len(body)):
        raise ProtocolError(f"SLCAN frame {line!r} has {len(body)} data digits, expected {n_data}", raw=line)
    try:
        return CanFrame(int(ident, 16), bytes.fromhex(body[:n_data]), extended, remote, dlc)
    except ConfigError as exc:
        raise ProtocolError(str(exc), raw=line) from exc


def encode_command(command: SlcanCommand) -> bytes:
    """Command line with CR."""
    return f"{command.code}{command.arg}".encode("ascii") + CR


def decode_command(line: bytes) -> SlcanCommand:
    """Decode a host command line (CR optional)."""
    text = line.rstrip(b"\r").decode("ascii", "replace")
    try:
        return SlcanCommand(text[:1], text[1:])
    except ConfigError as exc:
        raise ProtocolError(f"bad SLCAN command {line!r}: {exc}", raw=line) from exc


def decode_reply(line: bytes) -> SlcanReply:
    """Decode an adapter reply that is not a frame (CR, BEL, ``z``, ``V1013``, ``NA123``, ``F00``)."""
    if line == BEL:
        return ERROR
    text = line.rstrip(b"\r").decode("ascii", "replace")
    if text == "":
        return OK
    if text in ("z", "Z"):
        return SlcanReply("ack", text)
    kind = _REPLY_PREFIX.get(text[0])
    if kind is None or not text[1:].isalnum():
        raise ProtocolError(f"unknown SLCAN reply {line!r}", raw=line)
    return SlcanReply(kind, text[1:])


class SlcanDeframer:
    """Split an SLCAN stream at CR/BEL; role ``host`` reads an adapter, role ``adapter`` reads a host."""

    def __init__(self, role: Literal["host", "adapter"], max_line: int = MAX_LINE) -> None:
        if role not in ("host", "adapter"):
            raise ConfigError(f"role={role!r}: allowed 'host', 'adapter'")
        self.role = role
        self.stats = DeframerStats()
        self._lines = LineSplitter(CR + BEL, max_line, self.stats)

    def feed(self, chunk: bytes) -> list[CanFrame | SlcanReply | SlcanCommand | SlcanRejected]:
        """Frames, replies (host role) or commands (adapter role) completed by ``chunk``."""
        out: list[CanFrame | SlcanReply | SlcanCommand | SlcanRejected] = []
        for line, term in self._lines.feed(chunk):
            item = self._decode(line, term)
            if item is not None:
                out.append(item)
        return out

    def _decode(self, line: bytes, term: int) -> CanFrame | SlcanReply | SlcanCommand | SlcanRejected | None:
        try:
            if term == BEL[0]:
                if line or self.role == "adapter":
                    raise ProtocolError(f"BEL after {line!r}", raw=line + BEL)
                item: CanFrame | SlcanReply | SlcanCommand = ERROR
            elif line[:1] in (b"t", b"T", b"r", b"R"):
                item = decode_frame(line)
            elif self.role == "host":
                item = decode_reply(line)
            else:
                item = decode_command(line)
        except ProtocolError as exc:
            self.stats.bad_frames += 1
            self.stats.dropped_bytes += len(line) + 1
            return SlcanRejected(line, str(exc)) if self.role == "adapter" else None
        self.stats.frames += 1
        return item


def _is_hex(text: str, n: int) -> bool:
    return len(text) == n and all(c in "0123456789abcdefABCDEF" for c in text)
