"""SCIP 2.0 driver of the UXM-30LX-EW on a port chosen by URL: handshake, MD stream, robust decoding.

Device time: each scan is stamped with the sensor's 24-bit millisecond timestamp (step 0 of the scan),
unwrapped across the 2^24 ms wrap, in seconds. The host's clock never stamps data.

Robustness: the byte stream is cut at LF LF; inside a block the echo of the running MD request marks
where a reply starts, so bytes before it (garbage) and a reply cut short by the next one (truncated)
are counted apart from bad checksums; all are logged and dropped, never passed on. A device that sends
no scan for ``timeout_s`` (watchdog on an injected monotonic clock, used for nothing else) is reopened
and the stream restarted; a port that vanishes is reopened with backoff from inside ``poll``. After
every reopening the stream is armed again (QT, PP, BM, then the same MD request), as a real sensor ends
the stream when the host's connection drops; the scans sent meanwhile never arrive and show as a gap in
the timestamps, which the onboard counts as lines lost (estimator/onboard/accounting.py).

Every reply of the stream that arrives but gives no line is counted by reason (``stats.wire_rejects``:
checksum, truncated, unstable (0M), bad_status, undecodable), so that the onboard can tell the scans
that arrived unusable from the scans lost on the wire.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import serial

from estimator.drivers.device_time import CounterUnwrapper
from estimator.drivers.scip_framing import BlockSplitter, ScipDriverStats, check_pp, split_block
from estimator.drivers.transport import SerialPort, close_quietly, open_port
from estimator.errors import ConfigError, DeviceError, DeviceTimeout, ProtocolError
from estimator.protocols.samples import LRF_FIRST_STEP, LRF_LAST_STEP, ScanLine
from estimator.protocols.scip import (
    BmCommand,
    LaserStatus,
    MdCommand,
    PpCommand,
    QtCommand,
    ScanReply,
    ScipChecksumError,
    ScipCommand,
    ScipReply,
    Status,
    decode_reply,
)

__all__ = ["ScipDriver", "ScipDriverStats", "check_pp", "split_block"]

log = logging.getLogger(__name__)

READ_CHUNK = 65536
MAX_READS_PER_POLL = 64
COMMAND_READ_S = 0.02
"""Read timeout while waiting for a command's answer."""


def _no_reply(command: str, seen: bytes | bytearray) -> str:
    """What a port that did not answer a SCIP command showed: nothing, or bytes of another protocol."""
    if not seen:
        return f"no SCIP reply to {command} (the port stayed silent)"
    return f"bytes but no SCIP reply to {command} (wrong protocol? first bytes {bytes(seen)!r})"


class ScipDriver:
    """The LRF over SCIP 2.0: ``open``, ``start_stream``, then ``poll`` for ScanLines in device time."""

    def __init__(self, url: str, *, name: str = "lrf", timeout_s: float = 0.5, baudrate: int = 115200,
                 command_timeout_s: float = 0.5, backoff_s: tuple[float, float] = (0.05, 1.0),
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        for field, value in (("timeout_s", timeout_s), ("command_timeout_s", command_timeout_s)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"ScipDriver.{field}={value!r}: must be a finite number > 0")
        if not 0 < backoff_s[0] <= backoff_s[1]:
            raise ConfigError(f"ScipDriver.backoff_s={backoff_s!r}: need 0 < first <= last")
        self.url, self.name, self.timeout_s, self.baudrate = url, name, float(timeout_s), baudrate
        self.command_timeout_s = float(command_timeout_s)
        self.backoff_s = backoff_s
        self._monotonic = monotonic
        self.port: SerialPort | None = None
        self.stats = ScipDriverStats()
        self.pp: dict[str, int] = {}
        self._stream: MdCommand | None = None
        self._ending: MdCommand | None = None
        """The stream ended by ``stop``: its scans still on the wire are lines until the QT reply."""
        self.stream_closed = True
        """False from ``stop`` until the QT reply came: every scan of the ended stream has arrived then."""
        self._echo = b""
        self._splitter = BlockSplitter()
        self._time = CounterUnwrapper(24)
        self._last_scan_s = 0.0
        self._retry_at_s = 0.0
        self._backoff = backoff_s[0]

    # connection
    def open(self, handshake: bool = True) -> None:
        """Open the port; with ``handshake``: QT, PP (checked), BM. PortError, DeviceTimeout, DeviceError."""
        self.port = open_port(self.url, timeout_s=0.0, baudrate=self.baudrate, name=self.name)
        self._splitter.clear()
        if not handshake:
            return
        try:
            self._request(QtCommand())
            self.pp = check_pp(self._request(PpCommand()).items(), self.name)
            status = self._request(BmCommand()).status
            if status not in (Status.OK, LaserStatus.ALREADY_ON):
                raise DeviceError(f"{self.name}: BM answered {status} (laser malfunction?) on {self.url}")
        except DeviceError:  # before OSError: PortError and DeviceTimeout are OSErrors too
            self._close_port()
            raise
        except (serial.SerialException, OSError) as exc:
            self._close_port()
            raise DeviceError(f"{self.name}: port {self.url} failed during the handshake: {exc}") from exc
        self._splitter.clear()

    def _request(self, command: ScipCommand) -> ScipReply:
        """Send one command and wait (bounded by read count) for the reply carrying its echo."""
        assert self.port is not None
        line = command.encode()
        self.port.write(line)
        self.port.timeout = COMMAND_READ_S
        seen = bytearray()
        deadline = self._monotonic() + self.command_timeout_s
        try:
            for _ in range(50 * max(1, math.ceil(self.command_timeout_s / COMMAND_READ_S))):
                chunk = self.port.read(READ_CHUNK)
                if len(seen) < 64:
                    seen += chunk[:64 - len(seen)]
                blocks, _ = self._splitter.feed(chunk)
                for block in blocks:
                    reply = self._try_decode(block)
                    if isinstance(reply, ScipReply) and reply.echo == line[:-1]:
                        return reply
                if self._monotonic() > deadline:
                    break
        finally:
            self.port.timeout = 0.0
        raise DeviceTimeout(f"{self.name}: {self.url}: {_no_reply(line[:-1].decode(), seen)} "
                            f"within {self.command_timeout_s:g} s", raw=bytes(seen))

    @staticmethod
    def _try_decode(block: bytes) -> ScipReply | ScanReply | None:
        try:
            return decode_reply(block)
        except ProtocolError:
            return None

    def start_stream(self, start: int = LRF_FIRST_STEP, end: int = LRF_LAST_STEP, cluster: int = 1) -> None:
        """Request an unlimited MD stream of steps start..end in clusters of ``cluster``."""
        if not LRF_FIRST_STEP <= start <= end <= LRF_LAST_STEP:
            raise ConfigError(f"ScipDriver.start_stream start={start}, end={end}: "
                              f"need {LRF_FIRST_STEP} <= start <= end <= {LRF_LAST_STEP}")
        self._stream = MdCommand(start=start, end=end, cluster=cluster, skip=0, scans=0)
        self._ending = None
        self._echo = self._stream.echo(0)
        self._last_scan_s = self._monotonic()
        if self.port is not None:
            self.port.write(self._stream.encode())

    def stop(self) -> None:
        """End the stream (QT); the watchdog rests. The scans sent before the QT still come as lines."""
        if self._stream is not None:
            self._ending, self.stream_closed = self._stream, self.port is None
        self._stream = None
        self._send_quietly(QtCommand().encode())

    def __enter__(self) -> ScipDriver:
        """``with ScipDriver(url) as lrf:`` opens it (with the handshake) unless it is open already."""
        if self.port is None:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop and close the port (idempotent)."""
        if self.port is not None:
            self.stop()
        self._stream = None
        self._close_port()

    def _send_quietly(self, data: bytes) -> None:
        if self.port is None:
            return
        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as exc:
            log.info("%s: could not send %r: %s", self.name, data, exc)

    def _close_port(self) -> None:
        close_quietly(self.port)
        self.port = None
        self._ending, self.stream_closed = None, True  # nothing more of an ended stream can come

    # streaming
    def poll(self) -> list[ScanLine]:
        """Scan lines completed since the last call; recovers from silence and lost ports, never raises."""
        if self.port is None:
            if self._stream is not None:
                self._reconnect()
            return []
        try:
            data = self._read_available()
        except (serial.SerialException, OSError) as exc:
            self._lost(exc)
            return []
        lines = self._decode(data) if data else []
        now = self._monotonic()
        if lines:
            self._last_scan_s = now
        elif self._stream is not None and now - self._last_scan_s > self.timeout_s:
            self.stats.timeouts += 1
            log.warning("%s: no scan for %.3f s on %s; restarting the stream", self.name,
                        now - self._last_scan_s, self.url)
            self._close_port()
            self._retry_at_s = now
            self._reconnect()
        return lines

    def _read_available(self) -> bytes:
        assert self.port is not None
        data = bytearray()
        for _ in range(MAX_READS_PER_POLL):
            chunk = self.port.read(READ_CHUNK)
            if not chunk:
                break
            data += chunk
        return bytes(data)

    def _lost(self, exc: Exception) -> None:
        self.stats.port_losses += 1
        log.warning("%s: port %s lost: %s", self.name, self.url, exc)
        self._close_port()
        self._backoff = self.backoff_s[0]
        self._retry_at_s = self._monotonic()

    def _reconnect(self) -> None:
        now = self._monotonic()
        if now < self._retry_at_s:
            return
        stream = self._stream
        try:
            self.open()
            assert stream is not None
            self.start_stream(stream.start, stream.end, stream.cluster)
        except (DeviceError, serial.SerialException, OSError) as exc:
            self._close_port()
            self.stats.reconnect_failures += 1
            self._retry_at_s = now + self._backoff
            log.info("%s: reopening %s failed (%s); next try in %.2f s", self.name, self.url, exc,
                     self._backoff)
            self._backoff = min(2 * self._backoff, self.backoff_s[1])
            return
        self._ending, self.stream_closed = None, True
        self.stats.reconnects += 1
        self._backoff = self.backoff_s[0]
        log.info("%s: %s reopened, stream restarted", self.name, self.url)

    def _decode(self, data: bytes) -> list[ScanLine]:
        blocks, overflow = self._splitter.feed(data)
        if overflow:
            self._garbage(overflow, "without LF LF")
        out: list[ScanLine] = []
        for block in blocks:
            head, pieces = split_block(block, self._echo) if self._echo else (0, [block])
            if head:
                self._garbage(head, repr(block[:min(head, 32)]))
            for i, piece in enumerate(pieces):
                self._decode_piece(piece, out, cut=i < len(pieces) - 1)
        return out

    def _garbage(self, n: int, what: str) -> None:
        self.stats.garbage_bytes += n
        log.warning("%s: %d garbage bytes dropped: %s", self.name, n, what)

    def _decode_piece(self, piece: bytes, out: list[ScanLine], cut: bool) -> None:
        """Decode one reply; ``cut`` when the next reply's echo followed it in the same block."""
        try:
            reply = decode_reply(piece)
        except ProtocolError as exc:
            self._count_bad(piece, exc, cut)
            return
        if isinstance(reply, ScanReply):
            self._accept_scan(reply, out)
        elif reply.echo == b"QT":
            self._ending, self.stream_closed = None, True
        elif reply.echo == self._echo and reply.status != Status.OK:
            self.stats.dropped_status += 1
            self.stats.dropped_unstable += int(reply.status == Status.UNSTABLE)
            log.warning("%s: stream reply with status %s dropped", self.name, reply.status)
        elif self._echo and reply.echo != self._echo and len(reply.echo) == len(self._echo):
            self.stats.garbage_replies += 1  # the stream's echo with a flipped character
            log.warning("%s: reply of an unknown request %r dropped", self.name, reply.echo[:32])

    def _count_bad(self, piece: bytes, exc: ProtocolError, cut: bool) -> None:
        if cut:
            self.stats.dropped_truncated += 1
            log.warning("%s: scan cut short by the next one dropped: %s", self.name, exc)
        elif isinstance(exc, ScipChecksumError):
            self.stats.dropped_checksum += 1
            log.warning("%s: scan dropped, bad checksum: %s", self.name, exc)
        elif self._echo and piece.startswith(self._echo):
            self.stats.dropped_truncated += 1
            log.warning("%s: truncated or malformed scan dropped: %s", self.name, exc)
        else:
            self.stats.garbage_replies += 1
            self._garbage(len(piece) + 2, str(exc))

    def _accept_scan(self, reply: ScanReply, out: list[ScanLine]) -> None:
        stream = self._stream or self._ending
        same = stream is not None and (reply.command.start, reply.command.end, reply.command.cluster) == (
            stream.start, stream.end, stream.cluster)
        if not same or reply.status != Status.SCAN or not isinstance(reply.command, MdCommand):
            self.stats.dropped_status += 1
            log.warning("%s: scan of another request or status %s dropped", self.name, reply.status)
            return
        t_s = self._time.update_s(reply.timestamp_ms)
        self.stats.lines += 1
        out.append(reply.scan_line(t_s))
