"""Tilting LRF model (Hokuyo UXM-30LX-EW): one PyBullet rayTestBatch per 50 ms pan rotation.

Step k of a line is measured at t_line + k * rotation_s * step_deg / 360 from the LRF pose at that
time: the rover pose (world.rover_pose_at) and the tilt angle (TiltMotor.tilt_at) at each step.

Its errors are a preset (bench/sensors/lrf_model.py): with ``error`` None (the ``ideal`` preset) the
ranges carry Gaussian noise of ``range_noise_mm``; with an ``LrfErrorModel`` (the ``datasheet`` preset)
bench/sensors/lrf_datasheet.py measures each line. In both the draws are keyed (bench/draws.py): a
function of the seed and of the line's number since the draws' origin (``reseed``), never of the order
in which lines are cast.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from operator import itemgetter
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p

from bench.draws import STREAM_LRF_IDEAL, keyed_rng
from bench.rover.tilt_motor import TiltMotor
from bench.sensors.lrf_datasheet import measure_line, reported_time_s, run_bias_mm
from bench.sensors.lrf_geometry import beams_from_frames, frames_from_poses, pan_angles_rad
from bench.sensors.lrf_model import LrfErrorModel
from estimator.protocols.samples import LRF_DMIN_MM, LRF_NO_ECHO_MM, ScanLine
from estimator.validation import Problem, Validated, instance, integer, number

if TYPE_CHECKING:
    from bench.world import World  # the world imports its sensors and devices

LRF_TOO_NEAR_MM = 2
"""Error code the bench reports for a measured range below DMIN (any value < DMIN is an error code)."""
_EPS_S = 1e-9
_ID = itemgetter(0)
_FRACTION = itemgetter(2)
_NORMAL = itemgetter(4)


@dataclass(frozen=True)
class LrfModelConfig(Validated):
    """Scan geometry, timing, mounting, range limits and noise of the LRF."""

    steps: int = integer(761, 1)
    first_step_deg: float = number(-95.0)
    step_deg: float = number(0.25, 0.0, None, lo_open=True)
    rotation_s: float = number(0.05, 0.0, None, lo_open=True, doc="one pan rotation (one line)")
    mount_height_m: float = number(1.48, 0.0, None, lo_open=True)
    l_gap_m: float = number(0.1015, 0.0, None)
    max_range_m: float = number(30.0, 0.0, None, lo_open=True)
    min_range_mm: int = integer(LRF_DMIN_MM, 0)
    range_noise_mm: float = number(0.0, 0.0, None)
    seed: int = integer(0)
    collision_filter_mask: int = integer(-1)
    """Rays hit only bodies whose collision group ANDs with this mask (-1: all; e.g. exclude the rover)."""
    error: LrfErrorModel | None = instance(None, LrfErrorModel, optional=True,
                                           doc="the datasheet error model; None: the ideal preset")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The steps fit in one turn, and the minimum range lies below the maximum."""
        steps, step_deg = values["steps"], values["step_deg"]
        if steps * step_deg > 360.0:
            return [("steps", f"{steps!r} x step_deg {step_deg!r} is not allowed; allowed: a span of at "
                              "most 360 deg")]
        if values["min_range_mm"] >= values["max_range_m"] * 1000:
            return [("min_range_mm", f"{values['min_range_mm']!r} is out of range; allowed 0 <= value < "
                                     "max_range_m * 1000")]
        return []

    @property
    def step_s(self) -> float:
        """Time between two consecutive steps (rotation_s / 1440 for the UXM)."""
        return self.rotation_s * self.step_deg / 360.0

    @property
    def last_step_offset_s(self) -> float:
        """Time of the last step after step 0."""
        return (self.steps - 1) * self.step_s


@dataclass(frozen=True, eq=False)
class LineRays:
    """The rays of one scan line in the world: step times, tilt, origins, unit directions."""

    t_line_s: float
    t_steps_s: np.ndarray
    tilt_deg: np.ndarray
    origin: np.ndarray
    direction: np.ndarray


def ray_test(client_id: int, origin: np.ndarray, to: np.ndarray, mask: int = -1) -> tuple:
    """One single-threaded rayTestBatch from origin (N,3) to to (N,3); PyBullet's result tuples."""
    return p.rayTestBatch(origin, to, numThreads=1, collisionFilterMask=mask, physicsClientId=client_id)


def results_to_arrays(results: tuple) -> tuple[np.ndarray, np.ndarray]:
    """rayTestBatch results to (body ids (N,) int, hit fractions (N,)): the fastest way measured."""
    n = len(results)
    ids = np.fromiter(map(_ID, results), dtype=np.int64, count=n)
    fractions = np.fromiter(map(_FRACTION, results), dtype=float, count=n)
    return ids, fractions


def cast_rays(
    client_id: int, origin: np.ndarray, to: np.ndarray, mask: int = -1
) -> tuple[np.ndarray, np.ndarray]:
    """Cast N rays in one batch; returns (body ids (N,), -1 for no hit, and hit fractions (N,))."""
    return results_to_arrays(ray_test(client_id, origin, to, mask))


def cos_incidence(results: tuple, direction: np.ndarray) -> np.ndarray:
    """|cos| of the angle between each ray and the surface normal it hit (0 where nothing was hit)."""
    normals = np.array([_NORMAL(r) for r in results], dtype=float).reshape(-1, 3)
    cos = np.abs(np.einsum("ij,ij->i", normals, direction))
    ids = np.fromiter(map(_ID, results), dtype=np.int64, count=len(results))
    return np.where(ids >= 0, np.clip(cos, 0.0, 1.0), 0.0)


def with_intensities(line: ScanLine, values: np.ndarray) -> ScanLine:
    """The line carrying its intensities for the SCIP emulator's ME/GE replies (firmware_sim.scip.data)."""
    # ScanLine (estimator.protocols) has no intensity field; firmware_sim.scip.data.intensities_for reads
    # this attribute when the line has it (the pipeline dispatches on the exact type, so no subclass)
    object.__setattr__(line, "intensities", values)
    return line


def encode_ranges(range_m: np.ndarray, min_range_mm: int, max_range_m: float) -> np.ndarray:
    """Ranges (NaN: no hit) to integer mm with the UXM's error codes for no echo and too near."""
    valid = np.isfinite(range_m)
    mm = np.rint(np.where(valid, range_m, 0.0) * 1000.0)
    out = mm.astype(np.int32)
    out[mm < min_range_mm] = LRF_TOO_NEAR_MM
    out[~valid | (mm > max_range_m * 1000.0)] = LRF_NO_ECHO_MM
    return out


class LrfModel:
    """The LRF as a bench sensor: update() returns the ScanLine whose last step time has passed."""

    def __init__(self, config: LrfModelConfig | None, tilt_motor: TiltMotor) -> None:
        self.config = config or LrfModelConfig()
        self.tilt_motor = tilt_motor
        self._pan_rad = pan_angles_rad(self.config.steps, self.config.first_step_deg, self.config.step_deg)
        self._cos_pan, self._sin_pan = np.cos(self._pan_rad), np.sin(self._pan_rad)
        self._step_offsets_s = self.config.step_s * np.arange(self.config.steps)
        self._last_step_offset_s = self.config.last_step_offset_s
        self._t0_s: float | None = None
        self._next_line = 0
        self._origin_line = 0
        error = self.config.error
        self.bias_mm = run_bias_mm(error, self.config.seed) if error is not None else 0.0
        """The run's range offset (datasheet preset; 0 for ideal)."""

    def reseed(self, align_lines: int = 1) -> float:
        """Number the lines from the next one not yet cast (a HIL run does this when the onboard's plan
        begins), rounded up to a multiple of ``align_lines``; returns the new origin line's step-0 time.

        Line k after the origin gets the draws of a direct run's line k, whatever the run's start-up.
        """
        origin = self._next_line + (-self._next_line) % align_lines
        self._origin_line = origin
        return self.line_time(origin)

    def line_key(self, t_line_s: float) -> int:
        """The number of the line starting at t_line_s, counted from the draws' origin."""
        index = round((t_line_s - (self._t0_s or 0.0)) / self.config.rotation_s)
        return int(index) - self._origin_line

    def line_time(self, index: int) -> float:
        """Time of step 0 of line ``index`` (an exact multiple of rotation_s from the start)."""
        return (self._t0_s or 0.0) + index * self.config.rotation_s

    def update(self, world: World, t_prev_s: float, t_now_s: float) -> list[ScanLine]:
        """Cast every line whose last step time is <= t_now_s; start at t_prev_s on the first call."""
        if self._t0_s is None:
            self._t0_s = float(t_prev_s)
        self.tilt_motor.start(t_prev_s)
        self.tilt_motor.advance(t_now_s)
        lines = []
        while self.line_time(self._next_line) + self._last_step_offset_s <= t_now_s + _EPS_S:
            lines.append(self.scan_line(world, self.line_time(self._next_line)))
            self._next_line += 1
        return lines

    def line_rays(self, world: World, t_line_s: float) -> LineRays:
        """World-frame rays of the line starting at t_line_s, each from the pose at its own step time.

        A world with a pose history gives the rover frames interpolated from its physics steps
        (``rover_frames_at``, one matrix product a line); any other world its poses (``rover_pose_at``).
        """
        t_steps = t_line_s + self._step_offsets_s
        frames_at = getattr(world, "rover_frames_at", None)
        if frames_at is not None:
            frames = frames_at(t_steps)
        else:
            frames = frames_from_poses(*world.rover_pose_at(t_steps))
        tilt_deg = np.asarray(self.tilt_motor.tilt_at(t_steps), dtype=float)
        cfg = self.config
        origin, u = beams_from_frames(frames, np.deg2rad(tilt_deg), self._cos_pan, self._sin_pan,
                                      cfg.mount_height_m, cfg.l_gap_m)
        return LineRays(t_line_s, t_steps, tilt_deg, origin, u)

    def measure(self, world: World, rays: LineRays) -> tuple[ScanLine, dict[str, np.ndarray]]:
        """Cast the rays; return the ScanLine and the truth values of the line."""
        cfg = self.config
        to = rays.origin + cfg.max_range_m * rays.direction
        if cfg.error is not None:
            return self._measure_datasheet(world, rays, cfg.error, to)
        ids, fractions = cast_rays(world.client_id, rays.origin, to, cfg.collision_filter_mask)
        hit = ids >= 0
        true_m = np.where(hit, fractions * cfg.max_range_m, np.nan)
        noisy_m = true_m
        if cfg.range_noise_mm > 0:
            rng = keyed_rng(cfg.seed, STREAM_LRF_IDEAL, self.line_key(rays.t_line_s))
            noisy_m = true_m + rng.normal(0.0, cfg.range_noise_mm * 1e-3, cfg.steps)
        ranges_mm = encode_ranges(noisy_m, cfg.min_range_mm, cfg.max_range_m)
        line = ScanLine(t_s=rays.t_line_s, ranges_mm=ranges_mm)
        truth = {
            "tilt_deg": rays.tilt_deg,
            "hit_points_world": rays.origin + true_m[:, None] * rays.direction,
            "body_ids": ids,
            "range_true_m": true_m,
        }
        return line, truth

    def _measure_datasheet(self, world: World, rays: LineRays, error: LrfErrorModel,
                           to: np.ndarray) -> tuple[ScanLine, dict[str, np.ndarray]]:
        """The datasheet preset's line: mixed pixels, echo, noise, bias, intensity and timestamp."""
        cfg = self.config
        results = ray_test(world.client_id, rays.origin, to, cfg.collision_filter_mask)
        ids, fractions = results_to_arrays(results)
        true_m = np.where(ids >= 0, fractions * cfg.max_range_m, np.nan)
        cos = cos_incidence(results, rays.direction)
        key = self.line_key(rays.t_line_s)
        got = measure_line(error, true_m, cos, np.deg2rad(cfg.step_deg), cfg.seed, key, self.bias_mm)
        ranges_mm = encode_ranges(got.range_m, cfg.min_range_mm, cfg.max_range_m)
        intensity = np.where(ranges_mm >= cfg.min_range_mm, got.intensity, 0)
        t_s = reported_time_s(error, rays.t_line_s, cfg.seed, key)
        line = with_intensities(ScanLine(t_s=t_s, ranges_mm=ranges_mm), intensity)
        truth = {
            "tilt_deg": rays.tilt_deg,
            "hit_points_world": rays.origin + true_m[:, None] * rays.direction,
            "body_ids": ids,
            "range_true_m": true_m,
            "t_step0_s": rays.t_line_s,
            "cos_incidence": cos,
            "intensity": intensity,
            "sigma_mm": got.sigma_mm,
            "mixed": got.mixed,
        }
        return line, truth

    def scan_line(self, world: World, t_line_s: float) -> ScanLine:
        """Measure one line at t_line_s and record its truth on channel 'lrf' at the line's timestamp."""
        line, truth = self.measure(world, self.line_rays(world, t_line_s))
        world.truth.record("lrf", line.t_s, **truth)
        return line
