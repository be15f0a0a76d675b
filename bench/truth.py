"""Ground-truth log of the bench: named channels of time-stamped records.

Memory stays flat however long the world runs: a log can spill each channel to disk in chunks
(``spill_to``: a HIL run keeps its whole truth, in its run folder) or keep only the newest records
(``bound``: the ``devices`` command, where nobody judges the run). Reading a channel joins the chunks.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pandas as pd

from estimator.errors import ConfigError, DiskFullError, is_disk_full

_SCALARS = frozenset({float, int, bool, np.float64, np.int64, np.bool_})
"""Value types recorded as they are (no ``np.ndim`` asked of them)."""


def _stack(vals: list | deque) -> np.ndarray:
    vals = list(vals)
    return np.asarray(vals) if not vals or np.ndim(vals[0]) == 0 else np.stack(vals)


class TruthLog:
    """Named channels; each record is a time and named scalar or array values."""

    def __init__(self) -> None:
        self._channels: dict[str, dict[str, list | deque]] = {}
        self._chunks: dict[str, list[tuple[Path, float]]] = {}
        """Spilled chunk files of each channel, with the last time each holds."""
        self._spill_dir: Path | None = None
        self._chunk_records = 0
        self._max_records: int | None = None

    @property
    def names(self) -> list[str]:
        """Names of the channels recorded so far."""
        return list(self._channels)

    def value_names(self, name: str) -> list[str]:
        """The array names of a channel: ``t``, then its values in the order first recorded."""
        return self._keys(name, None)

    def spill_to(self, folder: str | Path, chunk_records: int = 200) -> None:
        """From now on write each channel to ``folder`` every ``chunk_records`` records (flat memory)."""
        if not isinstance(chunk_records, int) or chunk_records < 1:
            raise ConfigError(f"TruthLog.spill_to chunk_records={chunk_records!r}: an int >= 1")
        self._spill_dir = Path(folder)  # made at the first chunk: a run stopped before leaves no folder
        self._chunk_records = chunk_records

    def bound(self, max_records: int) -> None:
        """Keep only the newest ``max_records`` records of each channel (older ones are forgotten)."""
        if not isinstance(max_records, int) or max_records < 1:
            raise ConfigError(f"TruthLog.bound max_records={max_records!r}: an int >= 1")
        self._max_records = max_records
        for name, store in self._channels.items():
            self._channels[name] = {k: deque(v, maxlen=max_records) for k, v in store.items()}

    def _new_store(self, values: dict) -> dict[str, list | deque]:
        keys = ["t", *values]
        if self._max_records is not None:
            return {k: deque(maxlen=self._max_records) for k in keys}
        return {k: [] for k in keys}

    def record(self, channel: str, t_s: float, **values: npt.ArrayLike) -> None:
        """Append one record (time and values) to ``channel``; the value names must not change."""
        store = self._channels.get(channel)
        if store is None:
            store = self._new_store(values)
            self._channels[channel] = store
        elif set(values) != set(store) - {"t"}:
            raise ConfigError(
                f"TruthLog.record: channel {channel!r} has values {sorted(set(store) - {'t'})}, "
                f"got {sorted(values)}"
            )
        store["t"].append(float(t_s))
        for key, value in values.items():
            if type(value) not in _SCALARS and np.ndim(value):
                value = np.array(value, copy=True)
            store[key].append(value)
        if self._spill_dir is not None and len(store["t"]) >= self._chunk_records:
            self._spill(channel, store, self._spill_dir)

    def _spill(self, channel: str, store: dict[str, list | deque], spill_dir: Path) -> None:
        chunks = self._chunks.setdefault(channel, [])
        spill_dir.mkdir(parents=True, exist_ok=True)
        path = spill_dir / f"{channel}.{len(chunks):06d}.npz"
        try:
            np.savez(path, allow_pickle=True, **{key: _stack(vals) for key, vals in store.items()})
        except OSError as exc:
            path.unlink(missing_ok=True)  # no partial chunk left behind
            if is_disk_full(exc):
                raise DiskFullError.of(exc, path) from exc
            raise
        chunks.append((path, float(store["t"][-1])))
        for vals in store.values():
            vals.clear()

    def channel(self, name: str, since_s: float | None = None,
                keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Stacked arrays of a channel: ``t`` and one array per value name (spilled chunks included).

        ``since_s``: spilled chunks that end before this time are not read (the records returned
        still start at a chunk boundary; a caller that wants exactly ``t >= since_s`` selects them).
        ``keys``: only these arrays are read (a long run's line truth need not all be in memory at once).
        """
        wanted = self._keys(name, keys)
        chunks = self._chunks.get(name, [])
        parts = [self.chunk(name, k, wanted) for k in range(self.chunk_count(name))
                 if since_s is None or k >= len(chunks) or chunks[k][1] >= since_s]
        if not parts:  # every spilled chunk ends before since_s and none is in memory
            store = self._channels[name]
            parts = [{key: _stack(store[key]) for key in wanted}]
        return {key: np.concatenate([p[key] for p in parts]) if len(parts) > 1 else parts[0][key]
                for key in wanted}

    def chunk_count(self, name: str) -> int:
        """How many parts ``chunk`` reads a channel in: its spilled chunks, then the records in memory
        (counted when there are some, or when nothing was spilled)."""
        self._keys(name, None)
        chunks, t = self._chunks.get(name, []), self._channels[name]["t"]
        return len(chunks) + (1 if t or not chunks else 0)

    def chunk(self, name: str, k: int, keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Part ``k`` of a channel (0 <= k < chunk_count): the arrays of one spilled chunk (``keys`` only), or
        of the records still in memory; joined in order they make ``channel``."""
        wanted = self._keys(name, keys)
        chunks = self._chunks.get(name, [])
        if k < len(chunks):
            with np.load(chunks[k][0]) as data:
                return {key: data[key] for key in wanted}
        store = self._channels[name]
        return {key: _stack(store[key]) for key in wanted}

    def _keys(self, name: str, keys: Sequence[str] | None) -> list[str]:
        """The value names asked of a channel (all when None); ConfigError for an unknown channel or name."""
        store = self._channels.get(name)
        if store is None:
            raise ConfigError(f"TruthLog: unknown channel {name!r}; recorded: {self.names}")
        if keys is None:
            return list(store)
        unknown = [k for k in keys if k not in store]
        if unknown:
            raise ConfigError(f"TruthLog: channel {name!r} has no values {unknown}; it has {list(store)}")
        return list(keys)

    def __len__(self) -> int:
        return len(self._channels)

    def to_dataframe(self, name: str) -> pd.DataFrame:
        """The scalar values of a channel as a DataFrame (array values are left out)."""
        data = self.channel(name)
        return pd.DataFrame({k: v for k, v in data.items() if v.ndim == 1})

    def save_npz(self, path: str | Path) -> Path:
        """Write every channel to one .npz file, keys ``<channel>/<value>``."""
        arrays = {f"{name}/{key}": val for name in self._channels for key, val in self.channel(name).items()}
        path = Path(path)
        np.savez(path, allow_pickle=True, **arrays)
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")
