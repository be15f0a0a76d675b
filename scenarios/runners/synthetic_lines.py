"""Scan lines of the analytic terrain as the estimator receives them: level-frame points from noisy ranges.

The terrain and its exact ray caster are bench.terrain.analytic; this adds the sensor errors, the
standing rover's reference sweep and seeded matching cases, for the slip stage's tests, the section-5
reproductions (fig13, fig15) and the matching benchmarks. No bench run, no PyBullet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.rotations import attitude_matrix
from bench.terrain.analytic import AnalyticTerrain, TruePose, beam_geometry, cast, pose_on
from estimator.protocols.samples import LRF_ROTATION_S
from estimator.slip.reference.refmap import LevelLine


def level_points_from_ranges(ranges_m: np.ndarray, tilt_rad: float, roll: float, pitch: float,
                             yaw: float) -> np.ndarray:
    """Measured ranges to points in the level frame for the given (estimated) attitude."""
    c, u = beam_geometry(tilt_rad)
    p_rover = c[None, :] + ranges_m[:, None] * u
    return p_rover @ attitude_matrix(roll, pitch, yaw).T


@dataclass(frozen=True)
class Sensor:
    """Sensor errors of the synthetic LRF and attitude sensor."""

    range_noise_m: float = 0.01
    attitude_error_deg: float = 0.0
    tilt_error_deg: float = 0.0


def scan_line(
    terrain: AnalyticTerrain,
    pose: TruePose,
    tilt_rad: float,
    rng: np.random.Generator,
    sensor: Sensor = Sensor(),
    t_s: float = 0.0,
    velocity: np.ndarray | None = None,
) -> LevelLine:
    """One scan line as the estimator receives it: level-frame points from noisy ranges and attitude."""
    r = cast(terrain, pose, tilt_rad, velocity)
    r = r + rng.normal(0.0, sensor.range_noise_m, r.shape)
    att_err = np.deg2rad(sensor.attitude_error_deg) * rng.uniform(-1, 1, 3)
    tilt_meas = tilt_rad + np.deg2rad(sensor.tilt_error_deg) * rng.uniform(-1, 1)
    roll, pitch, yaw = pose.roll + att_err[0], pose.pitch + att_err[1], pose.yaw + att_err[2]
    pts = level_points_from_ranges(r, tilt_meas, roll, pitch, yaw)
    return LevelLine(t_s, pts, tilt_meas, roll, pitch, yaw)


def reference_lines(
    terrain: AnalyticTerrain, pose: TruePose, rng: np.random.Generator, sensor: Sensor = Sensor()
) -> list[LevelLine]:
    """The standing rover's full tilt sweep: 200 lines from 90 to 20 deg, 0.35 deg apart."""
    tilts = np.deg2rad(90.0 - 0.35 * np.arange(200))
    return [scan_line(terrain, pose, t, rng, sensor, t_s=LRF_ROTATION_S * i) for i, t in enumerate(tilts)]


def truth_offset(pose: TruePose, ref_pose: TruePose) -> np.ndarray:
    """Position of ``pose`` in the standing rover's level frame (what matching should return)."""
    return pose.position - ref_pose.position


def matched_lines(terrain_seed: int, rng_seed: int, n_lines: int, step_m: float, noise_m: float,
                  att_deg: float, prior_off_m: float = 0.0):
    """Seeded no-slip lines ``step_m`` apart on one random terrain, with its map and each line's prior.

    Returns the reference map and a list of (line, prior, true_y); the prior is the true previous
    position shifted by ``prior_off_m`` (the travel benchmarks and the matcher tests share it).
    """
    from estimator.slip.matching import MatchPrior
    from estimator.slip.reference.refmap import ReferenceMap

    ter = AnalyticTerrain.random(terrain_seed)
    p0 = pose_on(ter, 0.0, 0.0)
    rng = np.random.default_rng(rng_seed)
    rm = ReferenceMap.from_lines(reference_lines(ter, p0, rng, Sensor(noise_m)))
    out = []
    for i in range(n_lines):
        pose = pose_on(ter, 0.0, step_m * i)
        line = scan_line(ter, pose, np.deg2rad(rng.uniform(40, 60)), rng, Sensor(noise_m, att_deg))
        tru = truth_offset(pose, p0)
        out.append((line, MatchPrior(tru[1] - step_m + prior_off_m, step_m, 0.0, tru[2]), float(tru[1])))
    return rm, out
