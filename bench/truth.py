"""Ground-truth log of the bench: named channels of time-stamped records."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from estimator.errors import ConfigError


class TruthLog:
    """Named channels; each record is a time and named scalar or array values."""

    def __init__(self) -> None:
        self._channels: dict[str, dict[str, list]] = {}

    @property
    def names(self) -> list[str]:
        """Names of the channels recorded so far."""
        return list(self._channels)

    def record(self, channel: str, t_s: float, **values: object) -> None:
        """Append one record (time and values) to ``channel``; the value names must not change."""
        store = self._channels.get(channel)
        if store is None:
            store = {"t": [], **{k: [] for k in values}}
            self._channels[channel] = store
        elif set(values) != set(store) - {"t"}:
            raise ConfigError(
                f"TruthLog.record: channel {channel!r} has values {sorted(set(store) - {'t'})}, "
                f"got {sorted(values)}"
            )
        store["t"].append(float(t_s))
        for key, value in values.items():
            store[key].append(np.array(value, copy=True) if np.ndim(value) else value)

    def channel(self, name: str) -> dict[str, np.ndarray]:
        """Stacked arrays of a channel: ``t`` and one array per value name."""
        store = self._channels.get(name)
        if store is None:
            raise ConfigError(f"TruthLog: unknown channel {name!r}; recorded: {self.names}")
        return {key: np.asarray(vals) if not vals or np.ndim(vals[0]) == 0 else np.stack(vals)
                for key, vals in store.items()}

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
        np.savez(path, **arrays)
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")
