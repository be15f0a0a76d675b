"""What the onboard program leaves in its output folder: per-line results and reconstructions (.npz),
and summary.json with the counters (lines processed/lost, dropped frames, device statistics). Every file
is written atomically (estimator/onboard/atomic.py): a reader never sees a partial one.

Files: ``lines_<phase>.npz`` (one row per processed line), ``reconstruction_<phase>.npz``
(Reconstruction.save_npz) for phase in reference, moving; ``summary.json``. ``read_output`` reads a
folder back: the summary, each phase's lines as the LineResults that were written, and the slip stage's
records (estimator/onboard/slip_stage.py) when it ran.

A collector that spills (``ResultCollector.spill_to``: the onboard program's run) keeps at most
``SHARD_LINES`` lines of a phase in memory: every full batch is written at once as numbered shards,
``lines_<phase>.<k>.npz`` and ``reconstruction_<phase>.<k>.npz`` (k from 00000, uncompressed: a shard
is written within the drive's loop), the rest as the last shard at the end, so that its memory stays
flat however long it drives and a run stopped by a signal or a device fault leaves every line it
processed. The readers join a phase's shards (rows and line numbers counted on across them) into
what one file would hold.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from estimator.errors import DiskFullError
from estimator.geometry.pairing import Attitude
from estimator.geometry.region import PAPER_REGION, Region
from estimator.mapping.odometry import Pose
from estimator.mapping.pipeline import LineResult
from estimator.mapping.reconstruction import Reconstruction
from estimator.onboard.atomic import reserve_file, savez_atomic, write_atomic, write_over, write_text_atomic
from estimator.onboard.controller import SWEEPS
from estimator.onboard.slip_stage import TRAVEL_FILE, load_records
from estimator.protocols.samples import LRF_STEP_S
from estimator.slip.travel import TravelRecord

SUMMARY_FILE = "summary.json"
"""Name of the summary in the output folder."""


def lines_file(phase: str) -> str:
    """File name of the per-line results of one phase."""
    return f"lines_{phase}.npz"


def reconstruction_file(phase: str) -> str:
    """File name of the reconstruction of one phase."""
    return f"reconstruction_{phase}.npz"


SHARD_LINES = 200
"""Lines of a phase a spilling collector keeps in memory before it writes them as one shard."""


def shard_file(name: str, k: int) -> str:
    """File name of shard k of ``lines_<phase>`` or ``reconstruction_<phase>`` (name without .npz)."""
    return f"{name}.{k:05d}.npz"


def shard_paths(out_dir: str | Path, name: str) -> list[Path]:
    """The shards of one file name (without .npz) in the folder, in order."""
    return sorted(Path(out_dir).glob(f"{name}.[0-9][0-9][0-9][0-9][0-9].npz"))


class ResultCollector:
    """Per-phase line results and reconstructions of one run (in memory, or spilled to shards)."""

    def __init__(self, region: Region = PAPER_REGION, shard_lines: int = SHARD_LINES) -> None:
        self.region = region
        self.shard_lines = max(1, int(shard_lines))
        self.spill_dir: Path | None = None
        """Where full batches go as shards (None: every line stays in memory until ``write``)."""
        self._rows: dict[str, list[LineResult]] = {phase: [] for phase in SWEEPS}
        self._counts = dict.fromkeys(SWEEPS, 0)
        self._shards = dict.fromkeys(SWEEPS, 0)
        self.reconstructions = {phase: Reconstruction(region) for phase in SWEEPS}

    def spill_to(self, out_dir: Path) -> None:
        """Write every full batch of lines to ``out_dir`` as shards from now on (earlier shards removed)."""
        self.spill_dir = Path(out_dir)
        self.spill_dir.mkdir(parents=True, exist_ok=True)
        for phase in SWEEPS:
            for name in (lines_file(phase), reconstruction_file(phase)):
                for old in (*shard_paths(self.spill_dir, name[:-4]), self.spill_dir / name):
                    old.unlink(missing_ok=True)
        for phase in SWEEPS:
            if len(self._rows[phase]) >= self.shard_lines:
                self._spill(phase)

    def add(self, phase: str, result: LineResult) -> None:
        """One processed line of a phase."""
        self._rows[phase].append(result)
        t_steps = result.t_s + LRF_STEP_S * np.asarray(result.steps, dtype=float)
        self.reconstructions[phase].add(result.points_compensated, result.points_uncompensated, t_steps,
                                        line=self._counts[phase])
        self._counts[phase] += 1
        if self.spill_dir is not None and len(self._rows[phase]) >= self.shard_lines:
            self._spill(phase)

    @property
    def rows(self) -> dict[str, list[LineResult]]:
        """Every line of each phase so far (the spilled ones read back from their shards)."""
        if self.spill_dir is None:
            return self._rows
        return {phase: [*_shard_results(self.spill_dir, phase), *self._rows[phase]] for phase in SWEEPS}

    def counts(self) -> dict[str, int]:
        """Lines processed per phase."""
        return dict(self._counts)

    def _spill(self, phase: str) -> list[Path]:
        """The lines of a phase held in memory written as its next shard (lines and reconstruction)."""
        assert self.spill_dir is not None
        k = self._shards[phase]
        lines = _save_shard(self.spill_dir / shard_file(lines_file(phase)[:-4], k),
                            line_arrays(self._rows[phase]))
        recon = _save_shard(self.spill_dir / shard_file(reconstruction_file(phase)[:-4], k),
                            self.reconstructions[phase].to_arrays())
        self._shards[phase] = k + 1
        self._rows[phase] = []
        self.reconstructions[phase] = Reconstruction(self.region)
        return [lines, recon]

    def write(self, out_dir: Path) -> dict[str, str]:
        """Write the .npz files (a spilling collector: its last shards); returns their paths by name."""
        if self.spill_dir is not None and Path(out_dir).resolve() == self.spill_dir.resolve():
            paths = {}
            for phase in SWEEPS:
                if self._rows[phase] or not self._shards[phase]:
                    self._spill(phase)
                paths[f"lines_{phase}"] = str(self.spill_dir / shard_file(lines_file(phase)[:-4], 0))
                paths[f"reconstruction_{phase}"] = str(
                    self.spill_dir / shard_file(reconstruction_file(phase)[:-4], 0))
                paths[f"shards_{phase}"] = str(self._shards[phase])
            return paths
        paths = {}
        for phase in SWEEPS:
            rows = self.rows[phase]
            path = savez_atomic(out_dir / lines_file(phase), **line_arrays(rows))
            paths[f"lines_{phase}"] = str(path)
            arrays = _joined_reconstruction(self, phase)
            rpath = savez_atomic(out_dir / reconstruction_file(phase), **arrays)
            paths[f"reconstruction_{phase}"] = str(rpath)
        return paths


def _save_shard(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    """Arrays to one uncompressed .npz, atomically."""
    return write_atomic(path, lambda f: np.savez(f, allow_pickle=True, **arrays))


def _joined_reconstruction(collector: ResultCollector, phase: str) -> dict[str, np.ndarray]:
    """A phase's whole reconstruction: the spilled shards, then what is in memory."""
    now = collector.reconstructions[phase].to_arrays()
    if collector.spill_dir is None:
        return now
    shards = shard_paths(collector.spill_dir, reconstruction_file(phase)[:-4])
    return _join([*(_read(p) for p in shards), now])


def line_arrays(rows: list[LineResult]) -> dict[str, np.ndarray]:
    """Per-line columns (index, t_s, tilt_rad, roll/pitch/yaw_rad, pose, flags) and points.

    Every field of a LineResult is kept (``load_line_results`` gives the lines back): the pose as
    ``pose_t_s``, ``position_m`` (N, 3), ``pose_yaw_rad`` (from the start) and ``travel_m``; the points
    about the rover as ``local_compensated`` and ``local_uncompensated`` (concatenated, ``n_valid`` per line;
    the map in the start-level frame is reconstruction_<phase>.npz); the valid-range mask of every line as
    ``valid`` (concatenated, ``n_ranges`` per line).
    """
    return {
        "index": np.array([r.index for r in rows], dtype=np.int64),
        "t_s": np.array([r.t_s for r in rows], dtype=float),
        "tilt_rad": np.array([r.tilt_rad for r in rows], dtype=float),
        "roll_rad": np.array([r.attitude.roll for r in rows], dtype=float),
        "pitch_rad": np.array([r.attitude.pitch for r in rows], dtype=float),
        "yaw_rad": np.array([r.attitude.yaw for r in rows], dtype=float),
        "pose_t_s": np.array([r.pose.t_s for r in rows], dtype=float),
        "position_m": np.array([r.pose.position for r in rows], dtype=float).reshape(-1, 3),
        "pose_yaw_rad": np.array([r.pose.yaw for r in rows], dtype=float),
        "travel_m": np.array([r.pose.travel_m for r in rows], dtype=float),
        "travel_sigma_m": np.array([r.travel_sigma_m for r in rows], dtype=float),
        "attitude_changed": np.array([r.attitude_changed for r in rows], dtype=bool),
        "pose_held": np.array([r.pose_held for r in rows], dtype=bool),
        "after_gap": np.array([r.after_gap for r in rows], dtype=bool),
        "n_valid": np.array([len(r.steps) for r in rows], dtype=np.int64),
        "n_ranges": np.array([len(r.valid) for r in rows], dtype=np.int64),
        **_point_columns(rows),
    }


def _point_columns(rows: list[LineResult]) -> dict[str, np.ndarray]:
    """The lines' valid points concatenated, with their step number and row index; the range masks."""
    if not rows:
        return {"local_compensated": np.empty((0, 3)), "local_uncompensated": np.empty((0, 3)),
                "steps": np.empty(0, np.int64), "row": np.empty(0, np.int64), "valid": np.empty(0, bool)}
    return {
        "local_compensated": np.concatenate([r.local_compensated for r in rows]).reshape(-1, 3),
        "local_uncompensated": np.concatenate([r.local_uncompensated for r in rows]).reshape(-1, 3),
        "steps": np.concatenate([np.asarray(r.steps, dtype=np.int64) for r in rows]),
        "row": np.concatenate([np.full(len(r.steps), i, np.int64) for i, r in enumerate(rows)]),
        "valid": np.concatenate([np.asarray(r.valid, dtype=bool) for r in rows]),
    }


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


SUMMARY_RESERVED_BYTES = 64 * 1024
"""Room taken for summary.json when a run starts (``reserve_summary``): a summary is a few kB."""
PROVISIONAL = "provisional"
"""Key of the reserved summary: the program has not written its summary (it was killed, or is running)."""
SMALL_SUMMARY_KEYS = ("stopped_by", "device_failure", "stopped_in", "plan_done", "disk_full",
                      "lines_processed", "lines_lost", "line_accounting", "faults")
"""What a summary keeps when the disk is too full for the whole of it."""


def reserve_summary(out_dir: Path) -> Path:
    """A provisional summary.json padded to SUMMARY_RESERVED_BYTES, so the summary at the end has its
    room on a disk that fills during the run; DiskFullError when there is none now."""
    text = json.dumps({PROVISIONAL: True, "stopped_by": "killed"}).encode("utf-8")
    out_dir.mkdir(parents=True, exist_ok=True)
    return reserve_file(out_dir / SUMMARY_FILE, text, SUMMARY_RESERVED_BYTES)


def write_summary(out_dir: Path, summary: dict[str, Any]) -> Path:
    """Write summary.json atomically (non-finite numbers become null); on a full disk over the reserved
    bytes, the whole summary if it fits, else its SMALL_SUMMARY_KEYS (DiskFullError if even that fails)."""
    path = out_dir / SUMMARY_FILE
    text = json.dumps(_clean(summary), indent=2, sort_keys=True) + "\n"
    try:
        return write_text_atomic(path, text)
    except DiskFullError as full:
        small = {k: summary[k] for k in SMALL_SUMMARY_KEYS if k in summary} | {"truncated": str(full)}
        fits = len(text) <= SUMMARY_RESERVED_BYTES
        try:
            write_over(path, (text if fits else json.dumps(_clean(small), indent=2) + "\n").encode("utf-8"))
        except OSError as again:
            raise DiskFullError.of(again, path) from again
        return path


def _read(path: Path) -> dict[str, np.ndarray]:
    """Every array of one .npz file."""
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _join(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Shards' arrays as one file's: concatenated, each shard's ``row`` counted on from the rows before."""
    if len(parts) == 1:
        return parts[0]
    before = np.cumsum([0, *(len(p["t_s"]) for p in parts[:-1])])
    return {key: np.concatenate([p[key] + before[i] if key == "row" else p[key] for i, p in enumerate(parts)])
            for key in parts[0]}


def _phase_arrays(out_dir: str | Path, name: str) -> dict[str, np.ndarray]:
    """One phase file's arrays: its shards joined, or the single file."""
    shards = shard_paths(out_dir, name[:-4])
    return _join([_read(p) for p in shards]) if shards else _read(Path(out_dir) / name)


def load_lines(out_dir: str | Path, phase: str) -> dict[str, np.ndarray]:
    """Read back the per-line columns of one phase."""
    return _phase_arrays(out_dir, lines_file(phase))


def _shard_results(out_dir: Path, phase: str) -> list[LineResult]:
    """The lines of a phase's shards so far, as LineResults."""
    return [r for p in shard_paths(out_dir, lines_file(phase)[:-4]) for r in line_results(_read(p))]


def load_line_results(out_dir: str | Path, phase: str,
                      t_map: Callable[[float], float] | None = None) -> list[LineResult]:
    """Read back the lines of one phase as the LineResults written; ``t_map`` re-stamps each line's time.

    The pose's time moves with its line's. A file written before the pose, the points about the rover and
    the range masks were kept gives the pose the line's time and attitude yaw, the points less the
    position, and every range of a line valid.
    """
    return line_results(load_lines(out_dir, phase), t_map)


def line_results(c: dict[str, np.ndarray], t_map: Callable[[float], float] | None = None) -> list[LineResult]:
    """Per-line columns (``line_arrays``) as LineResults; ``t_map`` re-stamps each line's time."""
    n = len(c["t_s"])
    stamp = t_map or (lambda t: t)
    bounds = np.cumsum(c["n_ranges"])[:-1] if "n_ranges" in c else None
    masks = np.split(c["valid"], bounds) if bounds is not None else None
    rows = np.split(np.arange(len(c["steps"])), np.cumsum(c["n_valid"])[:-1]) if n else []
    out = []
    for i, sel in enumerate(rows):
        raw_t = float(c["t_s"][i])
        t_s = stamp(raw_t)
        pose_t = float(c["pose_t_s"][i]) + (t_s - raw_t) if "pose_t_s" in c else t_s
        yaw = float(c["pose_yaw_rad"][i] if "pose_yaw_rad" in c else c["yaw_rad"][i])
        x, y, z = (float(v) for v in c["position_m"][i])
        steps = c["steps"][sel]
        comp, unc = (c[f"local_{k}"][sel] if f"local_{k}" in c else c[f"points_{k}"][sel] - c["position_m"][i]
                     for k in ("compensated", "uncompensated"))
        out.append(LineResult(
            int(c["index"][i]) if "index" in c else i, t_s, float(c["tilt_rad"][i]),
            Attitude(float(c["roll_rad"][i]), float(c["pitch_rad"][i]), float(c["yaw_rad"][i])),
            Pose(pose_t, (x, y, z), yaw, float(c["travel_m"][i])), comp, unc, steps,
            masks[i] if masks is not None else np.ones(len(steps), bool),
            bool(c["attitude_changed"][i]), bool(c["pose_held"][i]),
            float(c["travel_sigma_m"][i]) if "travel_sigma_m" in c else math.nan,
            bool(c["after_gap"][i]) if "after_gap" in c else False))
    return out


def load_reconstruction(out_dir: str | Path, phase: str) -> dict[str, np.ndarray]:
    """Read back the reconstruction arrays of one phase (compensated, uncompensated, line, t_s)."""
    return _phase_arrays(out_dir, reconstruction_file(phase))


def load_summary(out_dir: str | Path) -> dict[str, Any]:
    """Read back summary.json (FileNotFoundError when only its reserved room is there)."""
    path = Path(out_dir) / SUMMARY_FILE
    summary: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    if summary.get(PROVISIONAL):
        raise FileNotFoundError(f"{path}: only the room reserved for it: the program wrote no summary")
    return summary


@dataclass(frozen=True)
class OnboardOutput:
    """What one onboard run produced: its summary, each sweep's lines and the slip stage's records.

    Read back from an output folder by ``read_output`` (HIL mode), or taken from the app in memory
    (direct mode): the judging step reads both alike.
    """

    summary: dict[str, Any]
    lines: dict[str, list[LineResult]]
    """The processed lines by phase (reference, moving), in time order."""
    records: list[TravelRecord] | None
    """The slip stage's per-line records (None when it did not run)."""

    @property
    def results(self) -> list[LineResult]:
        """The lines of the reference sweep, then those of the moving one."""
        return [line for phase in SWEEPS for line in self.lines.get(phase, [])]


def read_output(out_dir: str | Path, t_map: Callable[[float], float] | None = None) -> OnboardOutput:
    """An onboard output folder read back; ``t_map`` re-stamps every line and record time."""
    out = Path(out_dir)
    records = load_records(out, t_map) if (out / TRAVEL_FILE).exists() else None
    return OnboardOutput(load_summary(out), {phase: load_line_results(out, phase, t_map) for phase in SWEEPS},
                         records)
