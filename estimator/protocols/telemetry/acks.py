"""The alarm_acks packet's window, both ways: the rover's acknowledged set as fields, and back to ids.

The rover numbers its alarm changes from 0 (``alarm_event.alarm_id``, modulo ALARM_IDS); an
acknowledgement names one. alarm_acks carries the latest ACK_WINDOW changes, one bit each, so any
ground tool can show what any other acknowledged.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any

from estimator.protocols.telemetry.definitions import ACK_WINDOW, ALARM_IDS


def ack_fields(acknowledged: Collection[int], changes_sent: int) -> dict[str, int]:
    """alarm_acks field values: the latest ACK_WINDOW of ``changes_sent`` changes (numbered 0..n-1 in a
    run, before the modulo), bit i set when change first + i is in ``acknowledged``."""
    first = max(0, changes_sent - ACK_WINDOW)
    count = changes_sent - first
    bits = sum(1 << i for i in range(count) if first + i in acknowledged)
    return {"first_id": first % ALARM_IDS, "count": count, "acked": bits}


def acked_ids(values: Mapping[str, Any]) -> list[int]:
    """The alarm ids (as alarm_event.alarm_id gives them) an alarm_acks packet says are acknowledged."""
    first, count, bits = int(values["first_id"]), min(int(values["count"]), ACK_WINDOW), int(values["acked"])
    return [(first + i) % ALARM_IDS for i in range(count) if bits >> i & 1]
