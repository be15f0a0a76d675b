"""SCIP 2.0 replies (plain and scan), their encoding, and the host- and device-side deframers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols.deframing import DeframerStats, LineSplitter
from estimator.protocols.samples import ScanLine
from estimator.protocols.scip_codec import (
    ScipChecksumError,
    decode_kv_line,
    decode_timestamp,
    decode_values,
    encode_data_lines,
    encode_kv_line,
    encode_reply,
    encode_timestamp,
    encode_values,
    join_data_lines,
    strip_checksum,
    with_checksum,
)
from estimator.protocols.scip_commands import (
    CommandRules,
    MdCommand,
    ScipCommandError,
    _Scan,
)
from estimator.protocols.scip_parse import parse_command
from estimator.protocols.scip_status import Status

KV_COMMANDS = ("VV", "PP", "II")
"""Commands whose reply lines are ``KEY:VALUE;c``."""
HOST_RULES = CommandRules(amin=0, amax=9999)
"""The host accepts any step range in an echo (the sensor already checked it)."""
_SCAN_STATUS = {Status.OK, Status.SCAN}
"""The statuses of a reply that carries scan data (a GD answer, a streamed scan)."""


@dataclass(frozen=True)
class ScipReply:
    """A reply other than scan data: echo (no LF), two-character status, line payloads without checksums."""

    echo: bytes
    status: str
    lines: tuple[bytes, ...] = ()

    def is_kv(self) -> bool:
        """Whether the lines are ``KEY:VALUE`` lines (VV, PP, II)."""
        return self.echo[:2].decode("ascii", "replace") in KV_COMMANDS

    def items(self) -> dict[str, str]:
        """The ``KEY:VALUE`` lines as a dict."""
        pairs = (line.decode("ascii", "replace").partition(":") for line in self.lines)
        return {key: value for key, _, value in pairs}

    def timestamp_ms(self) -> int:
        """The 24-bit timestamp of a TM1 reply."""
        if not self.lines:
            raise ProtocolError(f"reply to {self.echo!r} has no timestamp line", raw=self.echo)
        return decode_timestamp(self.lines[0])

    def encode(self) -> bytes:
        """The reply on the wire (checksums added, ``;c`` for KV lines), ending LF LF."""
        if self.is_kv():
            lines = [encode_kv_line(*line.decode("ascii").split(":", 1)) for line in self.lines]
        else:
            lines = [with_checksum(line) for line in self.lines]
        return encode_reply(self.echo, self.status, lines)


@dataclass(frozen=True, eq=False)
class ScanReply:
    """One decoded scan (GD/GS/GE, or one scan of MD/MS/ME) with its sensor timestamp."""

    command: _Scan
    status: str
    timestamp_ms: int
    ranges: np.ndarray
    intensities: np.ndarray | None = None
    remaining: int | None = None

    def scan_line(self, t_s: float) -> ScanLine:
        """The project's ScanLine sample, stamped ``t_s`` (the caller converts device time)."""
        return ScanLine(t_s=t_s, ranges_mm=self.ranges, first_step=self.command.start,
                        cluster=max(self.command.cluster, 1))


def encode_scan_reply(command: _Scan, timestamp_ms: int, ranges: np.ndarray,
                      intensities: np.ndarray | None = None, remaining: int = 0,
                      status: str | None = None) -> bytes:
    """A scan reply on the wire: echo (MD: remaining count), status (99 MD, 00 GD), timestamp, data."""
    ranges = np.asarray(ranges)
    if len(ranges) != command.n_values():
        raise ConfigError(f"ranges has {len(ranges)} values, {command.NAME} needs {command.n_values()}")
    if (intensities is not None) != command.INTENSITY:
        need = "needs" if command.INTENSITY else "takes no"
        raise ConfigError(f"intensities: {command.NAME} {need} intensities")
    stream = isinstance(command, MdCommand)
    echo = command.echo(remaining) if isinstance(command, MdCommand) else command.encode()[:-1]
    values = ranges if intensities is None else np.column_stack([ranges, np.asarray(intensities)])
    data = encode_data_lines(encode_values(values, command.CHARS))
    lines = [with_checksum(encode_timestamp(timestamp_ms)), *data]
    return encode_reply(echo, status or (Status.SCAN if stream else Status.OK), lines)


def decode_reply(block: bytes) -> ScipReply | ScanReply:
    """Decode one complete reply (without its final LF LF); ProtocolError if any checksum or field is bad."""
    parts = block.split(b"\n")
    if len(parts) < 2 or not parts[0]:
        raise ProtocolError(f"SCIP reply without echo and status: {block[:80]!r}", raw=block)
    if not all(_printable(part) for part in parts):
        raise ProtocolError(f"non-printable bytes in SCIP reply {block[:80]!r}", raw=block)
    echo, status_line, rest = parts[0], parts[1], parts[2:]
    if len(status_line) != 3:
        raise ProtocolError(f"SCIP status line {status_line!r} is not 3 characters", raw=block)
    status = strip_checksum(status_line).decode("ascii")
    try:
        command = parse_command(echo, HOST_RULES)
    except ScipCommandError:
        if status in _SCAN_STATUS:
            raise ProtocolError(f"echo {echo!r} is no valid command", raw=block) from None
        return ScipReply(echo, status, tuple(strip_checksum(line) for line in rest))
    if isinstance(command, _Scan) and status in _SCAN_STATUS and rest:
        return _decode_scan(command, status, rest, block)
    if command.NAME in KV_COMMANDS:
        payloads = tuple(":".join(decode_kv_line(line)).encode("ascii") for line in rest)
    else:
        payloads = tuple(strip_checksum(line) for line in rest)
    return ScipReply(echo, status, payloads)


def _decode_scan(command: _Scan, status: str, lines: list[bytes], block: bytes) -> ScanReply:
    timestamp = decode_timestamp(strip_checksum(lines[0]))
    values = decode_values(join_data_lines(lines[1:]), command.CHARS)
    per_step = 2 if command.INTENSITY else 1
    if len(values) != command.n_values() * per_step:
        raise ProtocolError(f"{command.NAME} scan has {len(values)} values, expected "
                            f"{command.n_values() * per_step}", raw=block)
    remaining = command.scans if isinstance(command, MdCommand) else None
    if command.INTENSITY:
        return ScanReply(command, status, timestamp, values[0::2], values[1::2], remaining)
    return ScanReply(command, status, timestamp, values, None, remaining)


class ReplyDeframer:
    """Host side: split the sensor's stream at LF LF into checked replies; bad ones are counted, dropped."""

    def __init__(self, max_reply_bytes: int = 16384) -> None:
        if max_reply_bytes < 8:
            raise ConfigError(f"max_reply_bytes={max_reply_bytes}: allowed >= 8")
        self._max = max_reply_bytes
        self._buf = bytearray()
        self.stats = DeframerStats()

    def feed(self, chunk: bytes) -> list[ScipReply | ScanReply]:
        """Every reply completed by ``chunk``."""
        self._buf += chunk
        out: list[ScipReply | ScanReply] = []
        while (end := self._buf.find(b"\n\n")) >= 0:
            block = bytes(self._buf[:end])
            del self._buf[: end + 2]
            self._decode(block.lstrip(b"\n"), out)
        if len(self._buf) > self._max:
            self.stats.overflows += 1
            self.stats.dropped_bytes += len(self._buf) - 1
            del self._buf[:-1]
        return out

    def _decode(self, block: bytes, out: list[ScipReply | ScanReply]) -> None:
        if not block:
            return
        try:
            reply = decode_reply(block)
        except ProtocolError as exc:  # includes ScipChecksumError
            self.stats.dropped_bytes += len(block) + 2
            if isinstance(exc, ScipChecksumError):
                self.stats.bad_checksum += 1
            else:
                self.stats.bad_frames += 1
            return
        self.stats.frames += 1
        out.append(reply)


class CommandDeframer:
    """Device side: command lines ended by LF, CR or CRLF; empty lines ignored, overlong lines refused."""

    def __init__(self, max_line: int = 64) -> None:
        self.stats = DeframerStats()
        self._lines = LineSplitter(b"\n\r", max_line, self.stats)

    def feed(self, chunk: bytes) -> list[bytes]:
        """Complete non-empty command lines (without terminator), to hand to ``parse_command``."""
        lines = [line for line, _ in self._lines.feed(chunk) if line]
        self.stats.frames += len(lines)
        return lines


def _printable(text: bytes) -> bool:
    return all(0x20 <= b < 0x7F for b in text)

