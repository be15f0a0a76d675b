"""The onboard geometry pipeline: samples in (any interleaving), per-line results out.

A scan line is processed once the attitude and tilt buffers cover its rotation window (and,
when wheels are used, once odometry reaches past it, or wheel data is overdue by
``wheel_wait_s`` of device time: the pose is then held and the result flagged). Lines wait in
time order and are processed in time order. A line whose attitude, tilt or wheel samples around its
window lie more than ``max_data_gap_s`` apart (a bus that was away: an interpolation across the gap
would invent them) is dropped (``dropped_data_gap``) and the next line processed says so
(``after_gap``). Both the compensated and the uncompensated points
are kept, about the rover, with the pose the line is placed at (odometry position; yaw counted from
the start): a line is placed by its pose alone.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from estimator.geometry.compensation import DEFAULT_GEOMETRY, LrfGeometry, scan_line_points
from estimator.geometry.pairing import (
    DEFAULT_TOLERANCE_S,
    Attitude,
    Pairing,
    TimeSeries,
    line_window,
    step_times,
)
from estimator.geometry.region import PAPER_REGION, Region
from estimator.mapping.odometry import Odometry, OdometryConfig, Pose
from estimator.mapping.reconstruction import Reconstruction
from estimator.protocols.samples import AttitudeSample, ScanLine, TiltSample, WheelSample
from estimator.validation import Validated, flag, instance, integer, number


@dataclass(frozen=True)
class PipelineConfig(Validated):
    """Configuration of the onboard geometry pipeline."""

    geometry: LrfGeometry = instance(DEFAULT_GEOMETRY, LrfGeometry)
    odometry: OdometryConfig = instance(OdometryConfig(), OdometryConfig)
    average_attitude: bool = flag(False, doc="compensate each line with its mean attitude")
    attitude_change_threshold_deg: float = number(0.5, 0.0, None)
    region: Region = instance(PAPER_REGION, Region)
    use_wheels: bool = flag(True)
    keep_points: bool = flag(True, doc="keep every line's points in the pipeline's reconstruction (off: it "
                             "counts the lines only, for a consumer that keeps the results itself)")
    wheel_wait_s: float = number(0.25, 0.0, None, doc="device time a line waits for wheel data")
    max_data_gap_s: float = number(
        0.25, 0.0, None, lo_open=True,
        doc="device time between two attitude, tilt or wheel samples around a line beyond which the line is "
            "dropped (their period: 20 ms)")
    tolerance_s: float = number(DEFAULT_TOLERANCE_S, 0.0, None)
    buffer_samples: int = integer(4096, 2)
    max_pending_lines: int = integer(200, 2)
    max_results: int = integer(2000, 2)


@dataclass(frozen=True, eq=False)
class LineResult:
    """One processed scan line: its pairing, its points about the rover, and the pose it is placed at.

    The points are kept once, about the rover's position: ``local_compensated`` in the level frame (yaw
    from the start), ``local_uncompensated`` in the rover frame. The pose places them: the points in the
    start-level frame (``points_compensated``, ``points_uncompensated``) are the local ones at the
    pose's position. The pipeline places a line by wheel odometry; the slip stage
    (estimator.slip.placement) moves a moving line's pose to the travel measured around it instead, which
    stays on the ground under slip.
    """

    index: int
    t_s: float
    tilt_rad: float
    attitude: Attitude
    pose: Pose
    local_compensated: np.ndarray
    """(N, 3) attitude-compensated points about the rover's position (level frame, yaw from the start)."""
    local_uncompensated: np.ndarray
    """(N, 3) points in the rover frame (no attitude applied), about the rover's position."""
    steps: np.ndarray
    valid: np.ndarray
    attitude_changed: bool
    pose_held: bool = False
    travel_sigma_m: float = math.nan
    """Std of the line's placement along the track when it was placed by the estimated travel (else NaN)."""
    after_gap: bool = False
    """The first line processed after lines dropped for a gap in their data (what follows must not be
    differenced with what came before it)."""

    @cached_property
    def points_compensated(self) -> np.ndarray:
        """(N, 3) compensated points in the start-level frame: placed at the pose's position."""
        placed: np.ndarray = self.local_compensated + np.asarray(self.pose.position, dtype=float)
        return placed

    @cached_property
    def points_uncompensated(self) -> np.ndarray:
        """(N, 3) uncompensated points placed at the pose's position (the map without compensation)."""
        placed: np.ndarray = self.local_uncompensated + np.asarray(self.pose.position, dtype=float)
        return placed


class Pipeline:
    """Pairs, compensates and accumulates scan lines fed with decoded samples."""

    def __init__(self, config: PipelineConfig | None = None) -> None:
        self.config = config or PipelineConfig()
        c = self.config
        self.pairing = Pairing(c.buffer_samples, c.tolerance_s, c.average_attitude)
        self.odometry = Odometry(c.odometry)
        self.reconstruction = Reconstruction(c.region)
        self.stats = {"lines": 0, "dropped_early": 0, "dropped_overflow": 0, "dropped_at_flush": 0,
                      "results_overflow": 0, "wheels": 0, "dropped_data_gap": 0}
        self._lines: list[tuple[float, int, ScanLine]] = []
        self._wheels: deque[WheelSample] = deque()
        self._results: deque[LineResult] = deque()
        self._seq = 0
        self._latest_t = -math.inf
        self._wheel_times = TimeSeries(1, (False,), c.buffer_samples)
        """The wheel samples' times (their gaps)."""
        self._after_gap = False
        # each handler takes its own sample type
        self._handlers: dict[type, Callable[[Any], None]] = {
            AttitudeSample: self._add_attitude, TiltSample: self._add_tilt,
            WheelSample: self._add_wheel, ScanLine: self._add_line}

    def add(self, sample: AttitudeSample | TiltSample | WheelSample | ScanLine) -> None:
        """Feed one decoded sample; lines that became processable are processed."""
        handler = self._handlers.get(type(sample))
        if handler is None:
            valid = sorted(t.__name__ for t in self._handlers)
            raise TypeError(f"Pipeline.add got {type(sample).__name__}; valid sample types: {valid}")
        handler(sample)
        self._advance(final=False)

    def flush(self) -> int:
        """Process every line that can still be processed; return how many were."""
        before = self.stats["lines"]
        self._advance(final=True)
        return self.stats["lines"] - before

    def drain_results(self) -> list[LineResult]:
        """The results produced since the last call, in processing order."""
        out = list(self._results)
        self._results.clear()
        return out

    @property
    def pending_lines(self) -> int:
        """Lines waiting for their attitude, tilt or wheel data."""
        return len(self._lines)

    def _add_attitude(self, sample: AttitudeSample) -> None:
        self.pairing.add_attitude(sample)
        self._latest_t = max(self._latest_t, sample.t_s)

    def _add_tilt(self, sample: TiltSample) -> None:
        self.pairing.add_tilt(sample)
        self._latest_t = max(self._latest_t, sample.t_s)

    def _add_wheel(self, sample: WheelSample) -> None:
        if self.config.use_wheels:
            self._wheels.append(sample)
            self._wheel_times.append(sample.t_s, (0.0,))

    def _add_line(self, line: ScanLine) -> None:
        bisect.insort(self._lines, (line.t_s, self._seq, line))
        self._seq += 1
        if len(self._lines) > self.config.max_pending_lines:
            self._lines.pop(0)
            self.stats["dropped_overflow"] += 1

    def _advance(self, final: bool) -> None:
        """Process ready wheel samples and lines, in time order, until one must wait."""
        while True:
            self._advance_wheels()
            if not self._lines or not self._try_line(self._lines[0][2], final):
                break
            self._lines.pop(0)

    def _advance_wheels(self) -> None:
        """Integrate the wheel samples whose attitude is buffered."""
        while self._wheels:
            sample = self._wheels[0]
            last = self.odometry.pose
            t_mid = sample.t_s if last is None else 0.5 * (last.t_s + sample.t_s)
            att = self.pairing.attitude_at(t_mid) or self.pairing.attitude_at(sample.t_s)
            if att is None:
                if not self.pairing.attitude.covers(sample.t_s) and self._before_attitude(sample.t_s):
                    self._wheels.popleft()  # older than any attitude: can never be integrated
                    continue
                return
            self.odometry.update(self._wheels.popleft(), att.pitch, att.yaw)
            self.stats["wheels"] += 1

    def _before_attitude(self, t_s: float) -> bool:
        first = self.pairing.attitude.t_first
        return first is not None and t_s < first - self.pairing.attitude.tolerance_s

    def _try_line(self, line: ScanLine, final: bool) -> bool:
        """Process the line if it can be; True when it is done with (processed or dropped)."""
        if self.pairing.too_late(line):
            self.stats["dropped_early"] += 1
            return True
        if not self.pairing.covers(line):
            if final:
                self.stats["dropped_at_flush"] += 1
            return final
        t1 = line_window(line)[1]
        held = False
        if self.config.use_wheels:
            pose = self.odometry.pose
            if pose is None or pose.t_s < t1:
                if not (final or self._latest_t - t1 > self.config.wheel_wait_s):
                    return False
                held = True
        if self._data_gap_s(line, held) > self.config.max_data_gap_s:
            self.stats["dropped_data_gap"] += 1
            self._after_gap = True
            return True
        self._process(line, held)
        return True

    def _data_gap_s(self, line: ScanLine, held: bool) -> float:
        """The longest gap between the attitude, tilt (and, unless the pose is held, wheel) samples around
        the line's window."""
        t0, t1 = line_window(line)
        pairing = self.pairing
        gaps = [pairing.attitude.max_step(t0, t1), pairing.tilt.max_step(t0, t1)]
        if self.config.use_wheels and not held:
            gaps.append(self._wheel_times.max_step(t0, t1))
        return max(gaps)

    def _line_pose(self, t_s: float, yaw: float) -> Pose:
        """Pose of the rover at t_s (held at the latest, or the start, when odometry lags)."""
        self.odometry.start(t_s, yaw)
        if not self.config.use_wheels:
            return Pose(t_s, yaw=self.odometry.relative_yaw(yaw))
        pose = self.odometry.pose_at(t_s) or self.odometry.pose
        if pose is None:  # not reached: start() has recorded the start pose
            raise RuntimeError("odometry has no pose after its start")
        return pose

    def _tilt_at(self, t_s: float) -> float:
        """Tilt at t_s (a line without ranges is given its start's); NaN if not buffered."""
        tilt = self.pairing.tilt_at(t_s)
        return math.nan if tilt is None else tilt

    def _process(self, line: ScanLine, held: bool) -> None:
        """Pair, compensate, place and accumulate one line."""
        t0, t1 = line_window(line)
        attitude = self.pairing.line_attitude(line)
        tilt = self.pairing.line_tilt(line)
        if attitude is None or tilt is None:  # not reached: _try_line checked that the buffers cover it
            raise RuntimeError(f"line at {line.t_s} s processed before its attitude and tilt")
        threshold = math.radians(self.config.attitude_change_threshold_deg)
        changed = bool(self.pairing.attitude_changed(t0, t1, threshold))
        pose = self._line_pose(0.5 * (t0 + t1), attitude.yaw)
        yaw_rel = self.odometry.relative_yaw(attitude.yaw)
        pts = scan_line_points(line, tilt, attitude.roll, attitude.pitch, yaw_rel, self.config.geometry)
        mean_tilt = float(np.mean(tilt)) if len(tilt) else self._tilt_at(t0)
        index = self.reconstruction.n_lines
        result = LineResult(index, line.t_s, mean_tilt, attitude, pose, pts.compensated, pts.uncompensated,
                            pts.steps, pts.valid, changed, held, after_gap=self._after_gap)
        self._after_gap = False
        if self.config.keep_points:
            self.reconstruction.add(result.points_compensated, result.points_uncompensated,
                                    step_times(line)[pts.valid])
        else:
            self.reconstruction.n_lines += 1
        if len(self._results) >= self.config.max_results:
            self._results.popleft()
            self.stats["results_overflow"] += 1
        self._results.append(result)
        self.stats["lines"] += 1
