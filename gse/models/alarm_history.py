"""The alarm history (plain Python): every transition, filterable, exportable as CSV."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, fields
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gse.models.alarms import Alarm

EVENTS = ("raised", "cleared", "acknowledged", "shelved", "unshelved", "shelf expired", "suppressed",
          "unsuppressed", "stale", "fresh", "restart")
"""The kinds of history entry."""
CSV_LEFT_OUT = ("rx_s",)
"""Not exported: the operator's clock (monotonic live, the play clock in replay) means nothing outside the
tool; the export gives onboard time (t_s) and UTC (utc) instead."""


@dataclass(frozen=True)
class HistoryEntry:
    """One transition: what happened, to which alarm, at which onboard time, and the state after it."""

    event: str
    t_s: float
    rx_s: float | None
    source: str = ""
    level: int = 0
    name: str = ""
    value: float = math.nan
    threshold: float = math.nan
    sigma: float = math.nan
    state: str = ""
    occurrence: int = 0
    note: str = ""
    utc: str = ""
    """When the tool saw it, UTC (ISO 8601): the wall clock live, the recording's capture time in replay."""

    @classmethod
    def of(cls, event: str, alarm: Alarm | None, t_s: float, rx_s: float | None,
           value: float | None = None, note: str = "", utc_s: float | None = None) -> HistoryEntry:
        """An entry for ``alarm`` (None for the link's own events: stale, fresh, restart); ``utc_s``: epoch
        seconds when it was seen."""
        if event not in EVENTS:
            raise ValueError(f"history event {event!r}: must be one of {EVENTS}")
        utc = utc_text(utc_s)
        if alarm is None:
            return cls(event, t_s, rx_s, note=note, utc=utc)
        return cls(event, t_s, rx_s, alarm.source, alarm.level, alarm.name,
                   alarm.value if value is None else value, alarm.threshold, alarm.sigma, alarm.state.value,
                   alarm.occurrence, note, utc)


def utc_text(utc_s: float | None) -> str:
    """Epoch seconds as ISO 8601 UTC to the millisecond ('' for none)."""
    if utc_s is None or not math.isfinite(utc_s):
        return ""
    stamp = datetime.fromtimestamp(utc_s, tz=UTC).isoformat(timespec="milliseconds")
    return stamp.replace("+00:00", "Z")


@dataclass
class AlarmHistory:
    """The entries in order of arrival."""

    entries: list[HistoryEntry] = field(default_factory=list)

    def add(self, entry: HistoryEntry) -> None:
        """Append one entry."""
        self.entries.append(entry)

    def __len__(self) -> int:
        return len(self.entries)

    def filter(self, *, events: Iterable[str] | None = None, levels: Iterable[int] | None = None,
               t_from_s: float | None = None, t_to_s: float | None = None,
               text: str = "") -> list[HistoryEntry]:
        """The entries that match every given condition (onboard time range inclusive, text in any field)."""
        events = set(events) if events is not None else None
        if events is not None and not events <= set(EVENTS):
            raise ValueError(f"history filter events {sorted(events - set(EVENTS))}: allowed are {EVENTS}")
        levels = set(levels) if levels is not None else None
        needle = text.lower()
        out = []
        for e in self.entries:
            if events is not None and e.event not in events:
                continue
            if levels is not None and e.level not in levels:
                continue
            if t_from_s is not None and not e.t_s >= t_from_s:
                continue
            if t_to_s is not None and not e.t_s <= t_to_s:
                continue
            if needle and needle not in " ".join(str(v) for v in asdict(e).values()).lower():
                continue
            out.append(e)
        return out

    def to_csv(self, entries: Iterable[HistoryEntry] | None = None) -> str:
        """CSV text with a header row (NaN written as an empty field)."""
        buf = io.StringIO()
        names = [f.name for f in fields(HistoryEntry) if f.name not in CSV_LEFT_OUT]
        writer = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
        writer.writeheader()
        for e in self.entries if entries is None else entries:
            writer.writerow({k: _cell(v) for k, v in asdict(e).items() if k not in CSV_LEFT_OUT})
        return buf.getvalue()

    def export_csv(self, path: Path, entries: Iterable[HistoryEntry] | None = None) -> Path:
        """Write the CSV (all entries, or the filtered ones given) to path."""
        path.write_text(self.to_csv(entries), encoding="utf-8")
        return path


def _cell(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return "" if value is None else value
