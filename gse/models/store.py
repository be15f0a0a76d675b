"""The telemetry store (plain Python + numpy): time series against ONBOARD time, rover and bench apart.

A channel holds rows of named float fields, each row stamped with the onboard device time that
the packet carried; the store never records the ground's wall clock. Bench-only channels (the
simulator's truth, the scenario's progress) live in their own namespace, are marked as such, and
cannot be appended to or read as rover channels.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

ROVER, BENCH = "rover", "bench"
"""The two origins of data."""


class Channel:
    """A growable column store of (onboard time, fields...), capped at max_rows (the oldest go)."""

    def __init__(self, name: str, fields: Sequence[str], origin: str, max_rows: int = 200_000) -> None:
        if origin not in (ROVER, BENCH):
            raise ValueError(f"channel {name!r} origin {origin!r}: must be {ROVER!r} or {BENCH!r}")
        if max_rows < 2:
            raise ValueError(f"channel {name!r} max_rows={max_rows}: must be >= 2")
        self.name, self.fields, self.origin, self.max_rows = name, tuple(fields), origin, max_rows
        self._data = np.full((1024, 1 + len(self.fields)), np.nan)
        self._n = 0
        self.time_resets = 0

    @property
    def bench_only(self) -> bool:
        """True for the bench's own data (truth, progress), which is never the rover's."""
        return self.origin == BENCH

    def __len__(self) -> int:
        return self._n

    def append(self, t_s: float, values: Mapping[str, float]) -> None:
        """One row at onboard time t_s; a field not given is NaN, an unknown field is an error."""
        if not math.isfinite(t_s):
            raise ValueError(f"channel {self.name!r}: onboard time {t_s!r} is not a finite number")
        unknown = set(values) - set(self.fields)
        if unknown:
            raise ValueError(f"channel {self.name!r}: unknown fields {sorted(unknown)}; "
                             f"fields are {self.fields}")
        if self._n and t_s < self._data[self._n - 1, 0]:
            self.time_resets += 1
        if self._n == len(self._data):
            self._grow()
        row = self._data[self._n]
        row[0] = t_s
        for i, name in enumerate(self.fields, start=1):
            row[i] = float(values.get(name, math.nan))
        self._n += 1

    def _grow(self) -> None:
        if len(self._data) >= self.max_rows:
            keep = self.max_rows // 2
            self._data[:keep] = self._data[self._n - keep:self._n]
            self._n = keep
            return
        bigger = np.full((min(2 * len(self._data), self.max_rows), self._data.shape[1]), np.nan)
        bigger[:self._n] = self._data[:self._n]
        self._data = bigger

    def t(self) -> np.ndarray:
        """Onboard times of the rows (a view; do not modify)."""
        return self._data[:self._n, 0]

    def column(self, name: str) -> np.ndarray:
        """One field's values (a view; do not modify)."""
        try:
            i = self.fields.index(name) + 1
        except ValueError:
            raise KeyError(f"channel {self.name!r} has no field {name!r}; fields are {self.fields}") from None
        return self._data[:self._n, i]

    def window(self, t_from_s: float, t_to_s: float = math.inf) -> slice:
        """The rows with t_from_s <= t <= t_to_s (the times are taken as sorted)."""
        t = self.t()
        return slice(int(np.searchsorted(t, t_from_s, "left")), int(np.searchsorted(t, t_to_s, "right")))

    def last(self) -> dict[str, float] | None:
        """The latest row as a dict with 't_s', or None when empty."""
        if not self._n:
            return None
        row = self._data[self._n - 1]
        return {"t_s": float(row[0]), **{n: float(row[i]) for i, n in enumerate(self.fields, start=1)}}

    def clear(self) -> None:
        """Forget every row."""
        self._n = 0


@dataclass
class TelemetryStore:
    """Named channels of the rover and, apart, of the bench."""

    max_rows: int = 200_000
    rover: dict[str, Channel] = field(default_factory=dict)
    bench: dict[str, Channel] = field(default_factory=dict)

    def define(self, name: str, fields: Sequence[str], origin: str = ROVER) -> Channel:
        """Create (or return the same) channel; the name may not exist under the other origin."""
        own, other = (self.rover, self.bench) if origin == ROVER else (self.bench, self.rover)
        if name in other:
            raise ValueError(f"channel {name!r} is already a {('bench', 'rover')[origin == BENCH]} channel")
        if name not in own:
            own[name] = Channel(name, fields, origin, self.max_rows)
        return own[name]

    def append(self, name: str, t_s: float, origin: str = ROVER, **values: float) -> None:
        """Append a row to a defined channel of the given origin."""
        group = self.rover if origin == ROVER else self.bench
        if name not in group:
            raise KeyError(f"no {origin} channel {name!r}; {origin} channels are {sorted(group)}")
        group[name].append(t_s, values)

    def latest_t_s(self) -> float:
        """The newest onboard time of any rover channel (NaN when nothing arrived)."""
        times = [c.t()[-1] for c in self.rover.values() if len(c)]
        return float(max(times)) if times else math.nan

    def clear(self) -> None:
        """Forget every row of every channel (for a new run or a seek)."""
        for ch in (*self.rover.values(), *self.bench.values()):
            ch.clear()
