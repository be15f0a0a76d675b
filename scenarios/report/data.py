"""What a run folder holds, read once for the report: result.json, the judged arrays, the truth log, the
recording's telemetry and the onboard's summary. Each part is read on first use; a part that is missing
or unreadable is ``None`` with the reason in ``missing`` (a figure built on it says so in the page).

Files: ``result.json`` (verdict, criteria, metrics, faults, provenance), ``reconstruction.npz`` (the
judge's arrays: the standing scan's points, the moving scan compensated and not, the slip series when the
run estimated slip), ``truth.npz`` (the simulator's truth: rover pose and slip, attitude true and
measured, the LRF's true hit points), ``recording.mcap`` (the onboard's telemetry as it sent it) and
``onboard/summary.json`` (HIL: the onboard program's counters and phases).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.judging.npz_stream import iter_rows, npy_head

RECONSTRUCTION_FILE = "reconstruction.npz"
TRUTH_FILE = "truth.npz"
RECORDING_FILE = "recording.mcap"
ONBOARD_SUMMARY = Path("onboard") / "summary.json"
TELEMETRY_KINDS = ("scan_lines", "device_health", "alarm_event", "attitude")
"""The telemetry packets the figures use (the others are left undecoded)."""


@dataclass
class Telemetry:
    """The onboard's downlink packets of a run by kind: each a list of (device time s, field values)."""

    packets: dict[str, list[tuple[float, Mapping[str, Any]]]] = field(default_factory=dict)
    damage: str = ""

    def series(self, kind: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Times and values of one field of one packet kind (``t``: the times), in time order."""
        rows = self.packets.get(kind, [])
        t = np.array([r[0] for r in rows], dtype=float)
        v = t.copy() if name == "t" else np.array([float(r[1].get(name, np.nan)) for r in rows], dtype=float)
        order = np.argsort(t, kind="stable")
        return t[order], v[order]


class LazyNpz(Mapping[str, np.ndarray]):
    """The arrays of an .npz file, each read (and kept) on first use: a figure reads only what it draws."""

    def __init__(self, path: Path, prefix: str = "", cache: dict[str, np.ndarray] | None = None) -> None:
        self.path, self.prefix = path, prefix
        self._cache = {} if cache is None else cache
        with np.load(path, allow_pickle=False) as data:
            self._keys = [k[len(prefix):] for k in data.files if k.startswith(prefix)]

    def prefixed(self, prefix: str) -> LazyNpz:
        """The arrays whose names start with ``prefix``, named without it."""
        return LazyNpz(self.path, self.prefix + prefix, self._cache)

    def __getitem__(self, key: str) -> np.ndarray:
        full = self.prefix + key
        if full not in self._cache:
            if key not in self._keys:
                raise KeyError(key)
            with np.load(self.path, allow_pickle=False) as data:
                self._cache[full] = data[full]
        return self._cache[full]

    def rows(self, key: str) -> Iterator[np.ndarray]:
        """One array a block of rows at a time (read from the file unless it was read whole already): a
        long run's truth or moving scan is never all in memory at once."""
        full = self.prefix + key
        if full in self._cache:
            yield self._cache[full]
            return
        if key not in self._keys:
            raise KeyError(key)
        yield from iter_rows(self.path, full)

    def head(self, key: str) -> tuple[tuple[int, ...], np.dtype]:
        """Shape and dtype of one array, from its header (nothing read)."""
        if key not in self._keys:
            raise KeyError(key)
        return npy_head(self.path, self.prefix + key)

    def __contains__(self, key: object) -> bool:
        return key in self._keys  # without reading the array (Mapping's own would read it)

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


class RunData:
    """One run folder, its parts read on first use (``missing`` says why one is None)."""

    def __init__(self, folder: Path, result: Mapping[str, Any] | None = None) -> None:
        self.folder = Path(folder)
        self.missing: dict[str, str] = {}
        self._result = result

    @cached_property
    def result(self) -> dict[str, Any]:
        """result.json as written (an empty dict when there is none)."""
        if self._result is not None:
            return dict(self._result)
        path = self.folder / "result.json"
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            self.missing["result"] = f"{path.name}: {exc}"
            return {}
        return data if isinstance(data, dict) else {}

    @cached_property
    def scenario(self) -> dict[str, Any]:
        """The resolved scenario of the run as its provenance wrote it out (empty when there is none)."""
        import tomllib

        text = ((self.result.get("provenance") or {}).get("scenario") or {}).get("toml")
        try:
            return tomllib.loads(text) if isinstance(text, str) else {}
        except tomllib.TOMLDecodeError:
            return {}

    @property
    def metrics(self) -> Mapping[str, Any]:
        """The run's metrics."""
        metrics = self.result.get("metrics")
        return metrics if isinstance(metrics, Mapping) else {}

    def _npz(self, key: str, name: str) -> LazyNpz | None:
        path = self.folder / name
        if not path.is_file():
            self.missing[key] = f"the run wrote no {name}"
            return None
        try:
            return LazyNpz(path)
        except (OSError, ValueError) as exc:
            self.missing[key] = f"{name} unreadable: {exc}"
            return None

    @cached_property
    def arrays(self) -> LazyNpz | None:
        """The judge's arrays (reconstruction.npz), each read on first use."""
        return self._npz("arrays", RECONSTRUCTION_FILE)

    @cached_property
    def truth(self) -> LazyNpz | None:
        """The truth log (truth.npz): ``channel/field`` -> array, each read on first use."""
        return self._npz("truth", TRUTH_FILE)

    def truth_channel(self, channel: str) -> LazyNpz | None:
        """One channel of the truth log (rover, attitude, lrf): field -> array, or None."""
        truth = self.truth
        if truth is None:
            return None
        out = truth.prefixed(f"{channel}/")
        if not out:
            self.missing[f"truth:{channel}"] = f"{TRUTH_FILE} has no {channel} channel"
            return None
        return out

    @cached_property
    def telemetry(self) -> Telemetry | None:
        """The onboard's telemetry from recording.mcap."""
        path = self.folder / RECORDING_FILE
        if not path.is_file():
            self.missing["telemetry"] = f"the run wrote no {RECORDING_FILE}"
            return None
        from estimator.protocols.recording import TELEMETRY, read_recording
        from estimator.protocols.telemetry import decode_packet, definition

        wanted = {definition(kind).apid for kind in TELEMETRY_KINDS}

        def keep(topic: str, data: bytes) -> bool:  # the apid of the primary header: only the wanted kinds
            return topic == TELEMETRY and len(data) >= 2 and ((data[0] & 0x07) << 8 | data[1]) in wanted

        recording = read_recording(path, keep)  # the device bytes and the truth records are not kept
        out = Telemetry(damage=recording.damage if recording.damaged else "")
        for message in recording.messages:
            data = message.data
            try:
                packet = decode_packet(data)
            except Exception:  # a damaged packet is left out; the rest of the telemetry still counts
                continue
            out.packets.setdefault(packet.name, []).append((packet.t_s, packet.values))
        if not out.packets:
            self.missing["telemetry"] = f"{RECORDING_FILE} holds no onboard telemetry"
            return None
        return out

    @cached_property
    def onboard_summary(self) -> dict[str, Any] | None:
        """onboard/summary.json (HIL runs)."""
        path = self.folder / ONBOARD_SUMMARY
        if not path.is_file():
            self.missing["onboard_summary"] = f"the run wrote no {ONBOARD_SUMMARY}"
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            self.missing["onboard_summary"] = f"{ONBOARD_SUMMARY} unreadable: {exc}"
            return None
        return data if isinstance(data, dict) else None

    def scan_points(self) -> tuple[dict[str, Callable[[], Iterator[np.ndarray]]], str] | None:
        """The standing scan's and the moving scan's points (reference, uncompensated, compensated), each as
        blocks of rows read on each pass, and where they come from: the judge's arrays, else the onboard's
        own reconstruction shards (a HIL run that ended before it was judged); None when neither is there."""
        arrays = self.arrays
        if arrays is not None and "reference_points" in arrays:
            def judged(key: str) -> Callable[[], Iterator[np.ndarray]]:
                return lambda: arrays.rows(key) if key in arrays else iter(())
            return {"reference": judged("reference_points"),
                    "uncompensated": judged("moving_points_uncompensated"),
                    "compensated": judged("moving_points_compensated")}, RECONSTRUCTION_FILE
        onboard = self.folder / ONBOARD_SUMMARY.parent
        from estimator.onboard.results import reconstruction_file, shard_paths

        files = {}
        for phase in ("reference", "moving"):
            name = reconstruction_file(phase)
            files[phase] = shard_paths(onboard, name[:-4]) or ([onboard / name] if (onboard / name).is_file()
                                                                else [])
        if not any(files.values()):
            return None

        def shards(phase: str, key: str) -> Callable[[], Iterator[np.ndarray]]:
            return lambda: _shard_blocks(files[phase], key)
        return {"reference": shards("reference", "compensated"),
                "uncompensated": shards("moving", "uncompensated"),
                "compensated": shards("moving", "compensated")}, "the onboard's reconstruction shards"

    def phases(self) -> dict[str, tuple[float, float]]:
        """The plan's phases (reference, return, moving) in simulated seconds, where the run says them."""
        summary = self.onboard_summary or {}
        phases = summary.get("phases")
        if not isinstance(phases, Mapping):
            return {}
        return {str(k): (float(v[0]), float(v[1])) for k, v in phases.items()
                if isinstance(v, list | tuple) and len(v) == 2 and None not in v}


def _shard_blocks(paths: list[Path], key: str) -> Iterator[np.ndarray]:
    """One array of each of the onboard's reconstruction shards, a shard at a time (one unreadable is left
    out)."""
    for path in paths:
        try:
            with np.load(path) as data:
                block = data[key]
        except (OSError, ValueError, KeyError):
            continue
        yield block
