"""Packet accounting (plain Python): received by kind, rejected by kind and reason, the latest error."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

UNREADABLE = "unreadable"
"""The kind of a rejected packet whose header could not be read."""


@dataclass
class PacketCounters:
    """What arrived on the link, and what was refused (never silently dropped)."""

    received: Counter = field(default_factory=Counter)
    rejected: Counter = field(default_factory=Counter)
    reasons: Counter = field(default_factory=Counter)
    last_error: str = ""
    bytes_received: int = 0

    def ok(self, kind: str, n_bytes: int = 0) -> None:
        """One packet of ``kind`` decoded."""
        self.received[kind] += 1
        self.bytes_received += n_bytes

    def bad(self, kind: str, reason: str, message: str, n_bytes: int = 0) -> None:
        """One packet (or the damaged rest of a datagram) refused, with the codec's reason and text."""
        self.rejected[kind] += 1
        self.reasons[reason] += 1
        self.last_error = f"{kind}: {reason}: {message}"
        self.bytes_received += n_bytes

    @property
    def total_received(self) -> int:
        """Packets decoded, every kind."""
        return sum(self.received.values())

    @property
    def total_rejected(self) -> int:
        """Packets refused, every kind."""
        return sum(self.rejected.values())

    def to_dict(self) -> dict:
        """JSON-ready form (for the summary)."""
        return {"received": dict(sorted(self.received.items())),
                "rejected": dict(sorted(self.rejected.items())),
                "rejected_reasons": dict(sorted(self.reasons.items())), "received_total": self.total_received,
                "rejected_total": self.total_rejected, "last_error": self.last_error}
