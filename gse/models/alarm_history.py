"""The alarm history (plain Python): every transition, filterable, exportable as CSV."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gse.models.alarms import Alarm

EVENTS = ("raised", "cleared", "acknowledged", "shelved", "unshelved", "shelf expired", "suppressed",
          "unsuppressed", "stale", "fresh", "restart")
"""The kinds of history entry."""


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

    @classmethod
    def of(cls, event: str, alarm: Alarm | None, t_s: float, rx_s: float | None,
           value: float | None = None, note: str = "") -> HistoryEntry:
        """An entry for ``alarm`` (None for the link's own events: stale, fresh, restart)."""
        if event not in EVENTS:
            raise ValueError(f"history event {event!r}: must be one of {EVENTS}")
        if alarm is None:
            return cls(event, t_s, rx_s, note=note)
        return cls(event, t_s, rx_s, alarm.source, alarm.level, alarm.name,
                   alarm.value if value is None else value, alarm.threshold, alarm.sigma, alarm.state.value,
                   alarm.occurrence, note)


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
        names = [f.name for f in fields(HistoryEntry)]
        writer = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
        writer.writeheader()
        for e in self.entries if entries is None else entries:
            writer.writerow({k: _cell(v) for k, v in asdict(e).items()})
        return buf.getvalue()

    def export_csv(self, path: Path, entries: Iterable[HistoryEntry] | None = None) -> Path:
        """Write the CSV (all entries, or the filtered ones given) to path."""
        path.write_text(self.to_csv(entries), encoding="utf-8")
        return path


def _cell(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return "" if value is None else value
