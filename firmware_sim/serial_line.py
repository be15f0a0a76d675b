"""Baud-rate pacing of an emulated serial line, driven by simulated time."""

from __future__ import annotations

from dataclasses import dataclass

from estimator.validation import Validated, integer

BITS_PER_BYTE = 10
"""8N1: one start bit, eight data bits, one stop bit."""


@dataclass(frozen=True)
class SerialLineConfig(Validated):
    """A serial line: baud rate (0 = unpaced, as on a pty) and the transmit queue of the device's UART."""

    baud: int = integer(0, 0, doc="bits per second (0: unpaced)")
    queue_bytes: int = integer(4096, 1, doc="the UART's transmit queue")

    @property
    def bytes_per_s(self) -> float:
        """Throughput of the line (baud / 10)."""
        return self.baud / BITS_PER_BYTE


class SerialLine:
    """Transmit side of a UART: data leaves at baud/10 bytes per simulated second; overflow drops oldest."""

    def __init__(self, config: SerialLineConfig | None = None) -> None:
        self.config = config or SerialLineConfig()
        self._queue = bytearray()
        self._t_last_s: float | None = None
        self._credit_bytes = 0.0
        self.overrun_bytes = 0
        """Bytes lost because the queue was full (oldest first, as a real UART loses them)."""
        self.sent_bytes = 0

    @property
    def paced(self) -> bool:
        """True when the line honours a baud rate."""
        return self.config.baud > 0

    def push(self, data: bytes) -> bytes:
        """Queue data; returns what may be sent at once (everything when unpaced, nothing when paced)."""
        if not self.paced:
            self.sent_bytes += len(data)
            return bytes(data)
        self._queue += data
        excess = len(self._queue) - self.config.queue_bytes
        if excess > 0:
            del self._queue[:excess]
            self.overrun_bytes += excess
        return b""

    def release(self, now_s: float) -> bytes:
        """Bytes the line has carried since the last call (simulated time); empty when unpaced."""
        if not self.paced:
            return b""
        if self._t_last_s is None or now_s < self._t_last_s:
            self._t_last_s = now_s
            return b""
        self._credit_bytes += (now_s - self._t_last_s) * self.config.bytes_per_s
        self._t_last_s = now_s
        if not self._queue:
            self._credit_bytes = min(self._credit_bytes, 1.0)
            return b""
        n = min(int(self._credit_bytes), len(self._queue))
        self._credit_bytes -= n
        out = bytes(self._queue[:n])
        del self._queue[:n]
        self.sent_bytes += n
        return out
