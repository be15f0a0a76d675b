"""The event log (plain Python): what happened in the session, in the order the tool saw it.

Commands sent and their stages, the rover's replies, alarms raised, cleared, acknowledged and shelved,
rover restarts, the link going stale and coming back, and the archive's own troubles. Each event has
the UTC it was seen (the wall clock live, the recording's capture time in replay) and the onboard time
it belongs to (the packet's, or for what the operator did the latest onboard time known; NaN before any
telemetry). Alarm, restart and link events are taken from the alarm histories (``sync``), so the event
log and the history never disagree. Listeners (the session archive) get each event as it is added.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from gse.models.alarm_history import AlarmHistory, HistoryEntry, utc_text

KINDS = ("command", "reply", "verification", "alarm", "session", "link", "archive")
"""The kinds of event."""
CSV_COLUMNS = ("utc", "onboard_t_s", "kind", "text")
MAX_EVENTS = 200_000
"""Events kept for the display at most (the archive keeps every one); the oldest go first."""


@dataclass(frozen=True)
class Event:
    """One event: when (UTC, onboard time), what kind, a line for the operator and its data."""

    utc: str
    t_s: float
    kind: str
    text: str
    data: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> str:
        """One JSON object (NaN onboard time as null)."""
        return json.dumps({"utc": self.utc, "t_s": self.t_s if math.isfinite(self.t_s) else None,
                           "kind": self.kind, "text": self.text, "data": self.data},
                          allow_nan=False, default=str)

    @classmethod
    def from_json(cls, text: str | bytes) -> Event:
        """An event written by ``to_json``; ValueError if it is not one."""
        d = json.loads(text)
        if not isinstance(d, dict) or d.get("kind") not in KINDS or not isinstance(d.get("text"), str):
            raise ValueError(f"not an event: {str(text)[:80]!r}")
        t = d.get("t_s")
        data = d.get("data")
        return cls(str(d.get("utc", "")), float(t) if isinstance(t, int | float) else math.nan, d["kind"],
                   d["text"], data if isinstance(data, dict) else {})


def history_event(e: HistoryEntry, label: str = "") -> Event:
    """An alarm history entry as an event: link (stale, fresh), session (restart) or alarm; ``label`` names
    a ground alarm (a command alarm), whose note says what it is about instead of a value and a limit."""
    data = {"event": e.event, "source": e.source, "level": e.level, "name": e.name}
    if e.event == "stale":
        return Event(e.utc, e.t_s, "link", "link STALE: no telemetry in time", data)
    if e.event == "fresh":
        return Event(e.utc, e.t_s, "link", "link back: telemetry again", data)
    if e.event == "restart":
        return Event(e.utc, e.t_s, "session", f"rover restart: {e.note}", data)
    name = label or e.name.upper()
    judged = e.event in ("raised", "cleared") and not label   # the value and the limit it was judged on
    value = f" value {e.value:.3f}" if judged and math.isfinite(e.value) else ""
    limit = f" threshold {e.threshold:.3f}" if judged and math.isfinite(e.threshold) else ""
    note = f" ({e.note})" if e.note else ""
    return Event(e.utc, e.t_s, "alarm", f"alarm {name} {e.event}{value}{limit}{note}", data)


@dataclass
class EventLog:
    """The events in order; ``sync`` takes the new entries of the alarm histories."""

    entries: list[Event] = field(default_factory=list)
    listeners: list[Callable[[Event], None]] = field(default_factory=list)
    total: int = 0
    """Events added in all (the display keeps the last MAX_EVENTS)."""
    recorded: bool = False
    """True in the replay of a session archive: the events are the recorded ones, none derived again."""
    _seen: list[list[Any]] = field(default_factory=list)
    """[history, entries taken] of each history synced (found by identity: a history is not hashable)."""

    def add(self, kind: str, text: str, t_s: float, utc_s: float | None = None, utc: str = "",
            **data: Any) -> Event:
        """Add one event (``utc_s`` epoch seconds, or ``utc`` already ISO 8601)."""
        if kind not in KINDS:
            raise ValueError(f"event kind {kind!r}: allowed {KINDS}")
        return self.append(Event(utc or utc_text(utc_s), t_s, kind, text, data))

    def append(self, event: Event) -> Event:
        """Add an event as it is (a recorded one in replay); listeners get it."""
        self.entries.append(event)
        self.total += 1
        if len(self.entries) > MAX_EVENTS:
            del self.entries[:len(self.entries) - MAX_EVENTS]
        for listener in self.listeners:
            listener(event)
        return event

    def sync(self, history: AlarmHistory, label: Callable[[HistoryEntry], str] | None = None) -> None:
        """Take the entries added to ``history`` since the last call (nothing in a recorded replay)."""
        pair = next((p for p in self._seen if p[0] is history), None)
        if pair is None:
            pair = [history, 0]
            self._seen.append(pair)
        if not self.recorded:
            for e in history.entries[pair[1]:]:
                self.append(history_event(e, label(e) if label is not None else ""))
        pair[1] = len(history.entries)

    def forget(self) -> None:
        """Forget every event and history synced (a replay sought back: the log is rebuilt)."""
        self.entries.clear()
        self._seen.clear()
        self.total = 0

    def to_csv(self) -> str:
        """CSV with a header row: UTC, onboard time, kind, text."""
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(CSV_COLUMNS)
        for e in self.entries:
            writer.writerow((e.utc, f"{e.t_s:.3f}" if math.isfinite(e.t_s) else "", e.kind, e.text))
        return buf.getvalue()
