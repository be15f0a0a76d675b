"""Packet accounting (plain Python): received by kind, rejected by kind and reason, the latest error."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

SEQ_MODULO = 1 << 14
"""CCSDS sequence counts wrap at 16384."""
UNREADABLE = "unreadable"
"""The kind of a rejected packet whose header could not be read."""


@dataclass
class PacketCounters:
    """What arrived on the link, and what was refused (never silently dropped)."""

    received: Counter[str] = field(default_factory=Counter)
    rejected: Counter[str] = field(default_factory=Counter)
    reasons: Counter[str] = field(default_factory=Counter)
    last_error: str = ""
    bytes_received: int = 0
    missing: Counter[str] = field(default_factory=Counter)
    """Packets never received, by kind: gaps in each apid's 14-bit sequence count."""
    dropped: int = 0
    """Datagrams the tool itself dropped, unread, because it fell too far behind (its queue was full)."""
    dropped_bytes: int = 0
    """Bytes of those datagrams (the queue is bounded in bytes as well as in datagrams)."""
    refused_source: int = 0
    """Datagrams refused unread because they came from a host other than the rover's (a key is set)."""
    display_errors: Counter[str] = field(default_factory=Counter)
    """Redraws of a display that raised, by 'panel: exception type' (the others and the timer go on)."""
    _last_seq: dict[str, int] = field(default_factory=dict)

    def ok(self, kind: str, n_bytes: int = 0, seq_count: int | None = None) -> None:
        """One packet of ``kind`` decoded (its sequence count shows the packets lost before it)."""
        self.received[kind] += 1
        self.bytes_received += n_bytes
        self._sequence(kind, seq_count)

    def _sequence(self, kind: str, seq_count: int | None) -> None:
        """Count the packets of ``kind`` skipped before this sequence count (arrived, whether used or not)."""
        if seq_count is None:
            return
        last = self._last_seq.get(kind)
        if last is not None and seq_count != (last + 1) % SEQ_MODULO:
            gap = (seq_count - last - 1) % SEQ_MODULO
            if gap < SEQ_MODULO // 2:       # a big step back is a restarted sender, not a loss
                self.missing[kind] += gap
        self._last_seq[kind] = seq_count

    def bad(self, kind: str, reason: str, message: str, n_bytes: int = 0,
            seq_count: int | None = None) -> None:
        """One packet (or the damaged rest of a datagram) refused, with the codec's reason and text; a packet
        that decoded but could not be used gives its sequence count (it arrived: it is not missing)."""
        self.rejected[kind] += 1
        self.reasons[reason] += 1
        self.last_error = f"{kind}: {reason}: {message}"
        self.bytes_received += n_bytes
        self._sequence(kind, seq_count)

    @property
    def total_received(self) -> int:
        """Packets decoded, every kind."""
        return sum(self.received.values())

    @property
    def total_rejected(self) -> int:
        """Packets refused, every kind."""
        return sum(self.rejected.values())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (for the summary)."""
        return {"received": dict(sorted(self.received.items())),
                "rejected": dict(sorted(self.rejected.items())),
                "rejected_reasons": dict(sorted(self.reasons.items())), "received_total": self.total_received,
                "rejected_total": self.total_rejected, "last_error": self.last_error,
                "missing_by_sequence": dict(sorted(self.missing.items())), "dropped_by_tool": self.dropped,
                "dropped_bytes_by_tool": self.dropped_bytes, "refused_source": self.refused_source,
                "display_errors": dict(sorted(self.display_errors.items()))}
