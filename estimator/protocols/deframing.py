"""Shared pieces of the streaming deframers: drop counters and a bounded line splitter."""

from __future__ import annotations

from dataclasses import dataclass

from estimator.errors import ConfigError


@dataclass
class DeframerStats:
    """What a deframer passed on and what it dropped (counters only grow)."""

    frames: int = 0
    """Frames (replies, lines, CAN frames) passed on."""
    bad_frames: int = 0
    """Complete frames dropped because they did not decode (field count, syntax, values)."""
    bad_checksum: int = 0
    """Complete frames dropped because a checksum failed."""
    overflows: int = 0
    """Times the buffer hit its bound without a terminator and was emptied."""
    dropped_bytes: int = 0
    """Bytes thrown away: bad frames, overflows, garbage between frames."""

    def dropped(self) -> int:
        """Frames and overflow episodes dropped in all."""
        return self.bad_frames + self.bad_checksum + self.overflows


class LineSplitter:
    """Split a byte stream at any of the ``terminators``; a line longer than ``max_line`` is refused whole."""

    def __init__(self, terminators: bytes, max_line: int, stats: DeframerStats) -> None:
        if not terminators:
            raise ConfigError("terminators must not be empty")
        if max_line < 1:
            raise ConfigError(f"max_line={max_line}: allowed >= 1")
        self._terms = frozenset(terminators)
        self._max = max_line
        self._stats = stats
        self._buf = bytearray()
        self._discarding = False

    def feed(self, chunk: bytes) -> list[tuple[bytes, int]]:
        """Complete lines (without terminator) and the terminator byte that ended each."""
        out: list[tuple[bytes, int]] = []
        start = 0
        for i, byte in enumerate(chunk):
            if byte in self._terms:
                self._take(chunk[start:i], byte, out)
                start = i + 1
        self._append(chunk[start:])
        return out

    def pending(self) -> int:
        """Bytes waiting for a terminator."""
        return len(self._buf)

    def _take(self, tail: bytes, term: int, out: list[tuple[bytes, int]]) -> None:
        if self._discarding:
            self._stats.dropped_bytes += len(tail) + 1
            self._discarding = False
            self._buf.clear()
            return
        self._buf += tail
        if len(self._buf) > self._max:
            self._overflow()
            self._stats.dropped_bytes += 1
            self._discarding = False
            return
        out.append((bytes(self._buf), term))
        self._buf.clear()

    def _append(self, tail: bytes) -> None:
        if self._discarding:
            self._stats.dropped_bytes += len(tail)
            return
        self._buf += tail
        if len(self._buf) > self._max:
            self._overflow()

    def _overflow(self) -> None:
        self._stats.overflows += 1
        self._stats.dropped_bytes += len(self._buf)
        self._buf.clear()
        self._discarding = True
