"""SCIP stream framing for the driver: blocks at LF LF, replies found by their echo, PP checks, counters."""

from __future__ import annotations

from dataclasses import dataclass

from estimator.errors import DeviceError

MAX_BUFFER_BYTES = 16384
"""More bytes than this without LF LF are garbage."""
PP_NEEDED = ("AMIN", "AMAX", "AFRT", "ARES", "SCAN")


@dataclass
class ScipDriverStats:
    """What the driver passed on, dropped and recovered from (counters only grow)."""

    lines: int = 0
    dropped_checksum: int = 0
    dropped_truncated: int = 0
    dropped_status: int = 0
    """Stream replies with another status than 99 (0M among them), or scans of another request."""
    dropped_unstable: int = 0
    """Of dropped_status: the replies 0M (the sensor could not measure that scan: unstable)."""
    garbage_bytes: int = 0
    garbage_replies: int = 0
    """Whole blocks (one reply each) that were no reply of the stream: a corrupted echo, or noise."""
    timeouts: int = 0
    reconnects: int = 0
    reconnect_failures: int = 0
    port_losses: int = 0

    def wire_rejects(self) -> dict[str, int]:
        """The stream's replies that arrived but gave no line, by reason (each one scan the sensor sent)."""
        return {"checksum": self.dropped_checksum, "truncated": self.dropped_truncated,
                "unstable": self.dropped_unstable, "bad_status": self.dropped_status - self.dropped_unstable,
                "undecodable": self.garbage_replies}


def check_pp(items: dict[str, str], name: str = "lrf") -> dict[str, int]:
    """The numeric PP values the driver relies on; DeviceError when one is missing or insane."""
    values: dict[str, int] = {}
    for key in PP_NEEDED:
        try:
            values[key] = int(items[key])
        except (KeyError, ValueError):
            raise DeviceError(f"{name}: PP lacks a numeric {key} (got {items.get(key)!r})") from None
    amin, amax, afrt, ares = values["AMIN"], values["AMAX"], values["AFRT"], values["ARES"]
    if not (0 <= amin <= afrt <= amax < ares and 0 < values["SCAN"] <= 6000):
        raise DeviceError(f"{name}: PP values not sane: {values}")
    return values


class BlockSplitter:
    """Cuts the byte stream into blocks at LF LF, bounded."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> tuple[list[bytes], int]:
        """Completed blocks (leading LFs stripped) and the count of bytes dropped as overflow."""
        self._buf += data
        blocks = []
        while (end := self._buf.find(b"\n\n")) >= 0:
            block = bytes(self._buf[:end]).lstrip(b"\n")
            del self._buf[: end + 2]
            if block:
                blocks.append(block)
        dropped = 0
        if len(self._buf) > MAX_BUFFER_BYTES:
            dropped = len(self._buf)
            self._buf.clear()
        return blocks, dropped

    def clear(self) -> None:
        """Forget buffered bytes."""
        self._buf.clear()


def split_block(block: bytes, echo: bytes) -> tuple[int, list[bytes]]:
    """Bytes before the first ``echo`` (garbage) and the pieces starting at each ``echo`` in the block."""
    starts = []
    i = block.find(echo)
    while i >= 0:
        starts.append(i)
        i = block.find(echo, i + len(echo))
    if not starts:
        return 0, [block]
    ends = [*starts[1:], len(block)]
    return starts[0], [block[s:e].rstrip(b"\n") for s, e in zip(starts, ends, strict=True)]
