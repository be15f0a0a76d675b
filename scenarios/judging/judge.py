"""Judge a run: the onboard results against the simulator's truth (shared by every runner).

Metrics (mm unless named otherwise):
- ``compensated_mesh_error_mm`` / ``uncompensated_mesh_error_mm``: the paper's section 4.2
  measure, mean |Z - Z'(X, Y)| of the moving rover's points against a Delaunay mesh of the
  standing rover's (compensated) scan, over the paper's region.
- ``compensated_truth_error_mm``: equation 2 of every compensated moving point against the
  true hit point of its ray (from the truth log), in the same start-level frame.
- attitude ranges (truth) during the moving part, lines expected / processed / lost.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from estimator.errors import NoEstimate
from estimator.geometry.compensation import level_points
from estimator.geometry.frames import level_from_rover
from estimator.geometry.region import PAPER_REGION, Region
from estimator.mapping.pipeline import LineResult
from scenarios.format.timeline import Timeline
from scenarios.judging.accuracy import MeshReference, point_error
from scenarios.judging.npz_stream import Rows


@dataclass
class Judged:
    """Metrics of a run and the arrays worth saving."""

    metrics: dict
    arrays: dict


def split_phases(results: list[LineResult], tl: Timeline) -> tuple[list[LineResult], list[LineResult]]:
    """The standing reference lines and the moving lines."""
    ref = [r for r in results if tl.phase(r.t_s) == "reference"]
    moving = [r for r in results if tl.phase(r.t_s) == "moving"]
    return ref, moving


def standing_points(ref: list[LineResult], average: bool = True) -> np.ndarray:
    """Compensated points of the standing scan; with ``average`` one mean attitude for all lines.

    The rover stands still during the reference sweep, so its attitude is constant: averaging the
    sensor over the whole sweep removes most of its random error from the reference.
    """
    if not ref:
        return np.empty((0, 3))
    if not average:
        return np.concatenate([r.points_compensated for r in ref])
    roll = float(np.mean([r.attitude.roll for r in ref]))
    pitch = float(np.mean([r.attitude.pitch for r in ref]))
    out = []
    for r in ref:
        offset = np.asarray(r.pose.position)
        out.append(level_points(r.local_uncompensated, roll, pitch, 0.0) + offset)
    return np.concatenate(out)


def mesh_metrics(reference: np.ndarray, moving: list[LineResult], region: Region) -> dict:
    """Mean absolute and std of the mesh errors, compensated and uncompensated."""
    out: dict = {}
    try:
        mesh = MeshReference.from_points(reference, region)
    except NoEstimate as exc:
        return {"mesh_error": str(exc)}
    for name, attr in (("compensated", "points_compensated"), ("uncompensated", "points_uncompensated")):
        pts = np.concatenate([getattr(r, attr) for r in moving]) if moving else np.empty((0, 3))
        errs = mesh.mesh_errors(pts, region).errors
        out[f"{name}_mesh_error_mm"] = float(np.mean(np.abs(errs)) * 1e3) if len(errs) else float("nan")
        out[f"{name}_mesh_error_std_mm"] = float(np.std(errs) * 1e3) if len(errs) else float("nan")
        out[f"{name}_mesh_points"] = len(errs)
    comp, unc = out.get("compensated_mesh_error_mm"), out.get("uncompensated_mesh_error_mm")
    out["compensated_over_uncompensated"] = comp / unc if unc else float("nan")
    return out


def start_level_from_world(truth: dict) -> tuple[np.ndarray, np.ndarray]:
    """(rotation, origin) taking world points to the start-level frame of the rover at t = 0."""
    yaw0 = float(truth["yaw"][0])
    origin = np.array([truth["x"][0], truth["y"][0], truth["z"][0]])
    return level_from_rover(0.0, 0.0, yaw0).T, origin


def truth_point_errors(moving: list[LineResult], lrf_truth: dict, rover_truth: dict,
                       region: Region) -> np.ndarray:
    """Equation 2 of each compensated moving point in the region against its ray's true hit point."""
    rot, origin = start_level_from_world(rover_truth)
    index = {round(float(t), 6): i for i, t in enumerate(lrf_truth["t"])}
    errs = []
    for r in moving:
        i = index.get(round(r.t_s, 6))
        if i is None:
            continue
        true = (lrf_truth["hit_points_world"][i][r.steps] - origin) @ rot.T
        est = r.points_compensated
        keep = region.contains(est) & np.isfinite(true).all(axis=1)
        errs.append(point_error(est[keep], true[keep]))
    return np.concatenate(errs) if errs else np.empty(0)


def attitude_ranges(rover_truth: dict, tl: Timeline) -> dict:
    """True pitch and roll ranges (deg) during the moving part."""
    t = rover_truth["t"]
    sel = (t >= tl.move_start_s) & (t <= tl.move_end_s)
    out = {}
    for name in ("pitch", "roll"):
        vals = np.degrees(rover_truth[name][sel]) if sel.any() else np.array([np.nan])
        out[f"{name}_min_deg"], out[f"{name}_max_deg"] = float(np.min(vals)), float(np.max(vals))
    return out


def judge(results: Iterable[LineResult], truth, tl: Timeline, *, lines_emitted_moving: int,
          region: Region = PAPER_REGION, average_standing: bool = True) -> Judged:
    """All metrics of a run from the onboard line results and the truth log (a TruthLog).

    ``results`` is iterated several times (a list, or lines read back a shard at a time): the moving lines
    are judged block by block (``BLOCK_POINTS``) and never all held at once, the truth's hit points read a
    chunk at a time; the moving scan's arrays are ``Rows`` (written block by block by ``write_npz``).
    """
    ref = [r for r in results if tl.phase(r.t_s) == "reference"]
    moving = PhaseLines(results, tl, "moving")
    reference = standing_points(ref, average_standing)
    rover_truth = truth.channel("rover")
    streamed = judge_moving(reference, moving, LineTruth(truth), rover_truth, region)
    metrics: dict = {"reference_lines": len(ref), "moving_lines": streamed.lines,
                     "lines_expected": lines_emitted_moving,
                     "lines_lost": max(0, lines_emitted_moving - streamed.lines)}
    metrics.update(streamed.mesh)
    truth_errors = streamed.truth
    metrics["compensated_truth_error_mm"] = truth_errors.mean_abs() * 1e3 if truth_errors.n else float("nan")
    metrics.update(attitude_ranges(rover_truth, tl))
    heads = streamed.heads
    arrays = {"reference_points": reference,
              "moving_points_compensated": moving.points("points_compensated", heads),
              "moving_points_uncompensated": moving.points("points_uncompensated", heads)}
    return Judged(metrics, arrays)


BLOCK_POINTS = 500_000
"""Moving points judged at once (12 MB a set of coordinates): a long drive's are judged block by block; the
moving scan of every library scenario fits in one block, judged as one array as before."""


class PhaseLines:
    """The lines of ``results`` in one phase of the timeline, filtered again on each pass."""

    def __init__(self, results: Iterable[LineResult], tl: Timeline, phase: str) -> None:
        self.results, self.tl, self.phase = results, tl, phase

    def __iter__(self) -> Iterator[LineResult]:
        return (r for r in self.results if self.tl.phase(r.t_s) == self.phase)

    def blocks(self, max_points: int | None = None) -> Iterator[list[LineResult]]:
        """The lines in consecutive blocks of at most ``max_points`` points (BLOCK_POINTS; a longer line is
        a block of its own)."""
        max_points = BLOCK_POINTS if max_points is None else max_points
        block: list[LineResult] = []
        n = 0
        for r in self:
            if block and n + len(r.steps) > max_points:
                yield block
                block, n = [], 0
            block.append(r)
            n += len(r.steps)
        if block:
            yield block

    def points(self, attr: str, heads: list[tuple[tuple[int, ...], np.dtype]] | None = None) -> Rows:
        """One kind of the lines' points (``points_compensated``...) as Rows, a block of lines at a time."""
        def blocks() -> Iterator[np.ndarray]:
            for block in self.blocks():
                yield np.concatenate([getattr(r, attr) for r in block])
        return Rows(blocks, None if heads is None else (lambda: heads), np.empty((0, 3)))


class Moments:
    """Count, mean |e| and standard deviation of errors given block by block; with one block, exactly
    np.mean(np.abs(e)) and np.std(e) of it (the blocks combined by Chan's formula otherwise)."""

    def __init__(self) -> None:
        self._blocks: list[tuple[int, float, float, float, float, float]] = []

    def add(self, errors: np.ndarray) -> None:
        """The errors of one block (none: nothing)."""
        e = np.asarray(errors, dtype=float)
        if not len(e):
            return
        mean = float(np.mean(e))
        self._blocks.append((len(e), float(np.sum(np.abs(e))), mean, float(np.sum((e - mean) ** 2)),
                             float(np.mean(np.abs(e))), float(np.std(e))))

    @property
    def n(self) -> int:
        """How many errors were given."""
        return sum(b[0] for b in self._blocks)

    def mean_abs(self) -> float:
        """Mean |e| (NaN for none)."""
        if len(self._blocks) == 1:
            return self._blocks[0][4]
        return sum(b[1] for b in self._blocks) / self.n if self._blocks else float("nan")

    def std(self) -> float:
        """Population standard deviation of e (NaN for none)."""
        if len(self._blocks) == 1:
            return self._blocks[0][5]
        if not self._blocks:
            return float("nan")
        n, mean, m2 = 0, 0.0, 0.0
        for nb, _, mb, m2b, _, _ in self._blocks:
            total = n + nb
            delta = mb - mean
            mean += delta * nb / total
            m2 += m2b + delta * delta * n * nb / total
            n = total
        return float(np.sqrt(m2 / n))


class LineTruth:
    """The LRF's true hit points of each line by its time (as ``truth_point_errors`` matches them), a
    chunk of the truth read when a line needs it: the line times are held, not the hit points."""

    CHANNEL = "lrf"

    def __init__(self, truth) -> None:
        self.truth = truth
        parts = [truth.chunk(self.CHANNEL, k, ["t"])["t"] for k in range(truth.chunk_count(self.CHANNEL))]
        times = np.concatenate(parts) if parts else np.empty(0)
        self.index = {round(float(t), 6): i for i, t in enumerate(times)}
        self.starts = np.cumsum([0, *(len(p) for p in parts)])
        self._chunk: tuple[int, np.ndarray] | None = None

    def hits(self, t_s: float) -> np.ndarray | None:
        """The true hit points (world frame) of the line at ``t_s``, None when the truth has no such line."""
        i = self.index.get(round(t_s, 6))
        if i is None:
            return None
        k = int(np.searchsorted(self.starts, i, side="right")) - 1
        if self._chunk is None or self._chunk[0] != k:
            self._chunk = (k, self.truth.chunk(self.CHANNEL, k, ["hit_points_world"])["hit_points_world"])
        return self._chunk[1][i - self.starts[k]]


@dataclass
class MovingJudged:
    """What one pass over the moving lines measured: their count, the mesh metrics, the truth errors and
    the shape of each block's points (for writing them)."""

    lines: int
    mesh: dict
    truth: Moments
    heads: list[tuple[tuple[int, ...], np.dtype]]


def judge_moving(reference: np.ndarray, moving: PhaseLines, line_truth: LineTruth, rover_truth: dict,
                 region: Region) -> MovingJudged:
    """One pass over the moving lines, a block at a time: the mesh errors (``mesh_metrics``) and the
    equation-2 errors against the truth (``truth_point_errors``)."""
    try:
        mesh: MeshReference | None = MeshReference.from_points(reference, region)
        failed = ""
    except NoEstimate as exc:
        mesh, failed = None, str(exc)
    kinds = {"compensated": Moments(), "uncompensated": Moments()}
    truth_errors = Moments()
    rot, origin = start_level_from_world(rover_truth)
    lines, heads = 0, []
    for block in moving.blocks():
        lines += len(block)
        comp = np.concatenate([r.points_compensated for r in block])
        heads.append((comp.shape, comp.dtype))
        if mesh is not None:
            kinds["compensated"].add(_mesh_errors(mesh, comp, region))
            unc = np.concatenate([r.points_uncompensated for r in block])
            kinds["uncompensated"].add(_mesh_errors(mesh, unc, region))
        truth_errors.add(_block_truth_errors(block, line_truth, rot, origin, region))
    return MovingJudged(lines, {"mesh_error": failed} if mesh is None else _mesh_summary(kinds),
                        truth_errors, heads)


QUERY_POINTS = 50_000
"""Points looked up in the mesh at once (its search's temporaries grow with the points asked)."""


def _mesh_errors(mesh: MeshReference, points: np.ndarray, region: Region) -> np.ndarray:
    """Z - Z' of the points (``MeshReference.mesh_errors``), looked up QUERY_POINTS at a time: the same
    errors in the same order (each point's is its own)."""
    parts = [mesh.mesh_errors(points[i:i + QUERY_POINTS], region).errors
             for i in range(0, len(points), QUERY_POINTS)]
    return np.concatenate(parts) if parts else np.empty(0)


def _block_truth_errors(block: list[LineResult], line_truth: LineTruth, rot: np.ndarray, origin: np.ndarray,
                        region: Region) -> np.ndarray:
    errs = []
    for r in block:
        hits = line_truth.hits(r.t_s)
        if hits is None:
            continue
        true = (hits[r.steps] - origin) @ rot.T
        est = r.points_compensated
        keep = region.contains(est) & np.isfinite(true).all(axis=1)
        errs.append(point_error(est[keep], true[keep]))
    return np.concatenate(errs) if errs else np.empty(0)


def _mesh_summary(kinds: dict[str, Moments]) -> dict:
    """The metrics of ``mesh_metrics`` from each kind's errors."""
    out: dict = {}
    for name, moments in kinds.items():
        out[f"{name}_mesh_error_mm"] = moments.mean_abs() * 1e3 if moments.n else float("nan")
        out[f"{name}_mesh_error_std_mm"] = moments.std() * 1e3 if moments.n else float("nan")
        out[f"{name}_mesh_points"] = moments.n
    comp, unc = out.get("compensated_mesh_error_mm"), out.get("uncompensated_mesh_error_mm")
    out["compensated_over_uncompensated"] = comp / unc if unc else float("nan")
    return out


def lines_in_phase(lrf_truth_t: np.ndarray, tl: Timeline, phase: str = "moving") -> int:
    """How many lines the LRF model produced during a phase."""
    return int(sum(tl.phase(float(t)) == phase for t in lrf_truth_t))
