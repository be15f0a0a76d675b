"""Analytic terrain and a vectorised LRF ray caster (no PyBullet, no estimator geometry).

For the slip tests and the section-5 reproductions that need many terrains fast; the PyBullet
bench is the reference wherever its run time allows.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from estimator.protocols.samples import LRF_FRONT_STEP, LRF_STEP_RAD, LRF_STEP_S, LRF_STEPS
from estimator.slip.reference.refmap import LevelLine

MOUNT_M = np.array([0.0, 0.0, 1.48])
L_GAP_M = 0.1015
TREAD_M = 0.54
WHEEL_BASE_M = 0.8
PAN_RAD = (np.arange(LRF_STEPS) - LRF_FRONT_STEP) * LRF_STEP_RAD


@dataclass(frozen=True)
class AnalyticTerrain:
    """Analytic random terrain z(x, y): a tilted plane, gentle undulation and Gaussian bumps."""

    sx: float
    sy: float
    waves: np.ndarray  # (k, 4): amplitude, kx, ky, phase
    bumps: np.ndarray  # (b, 4): height, x0, y0, sigma

    @classmethod
    def random(cls, seed: int, slope_deg: float = 5.0, n_bumps: int = 8,
               bump_m: float = 0.3) -> AnalyticTerrain:
        """A seeded terrain with slopes up to about ``slope_deg`` and bumps up to ``bump_m`` high."""
        rng = np.random.default_rng(seed)
        plane = np.tan(np.deg2rad(0.6 * slope_deg))
        sx, sy = rng.uniform(-plane, plane, 2)
        k = 3
        wavelength = rng.uniform(1.5, 4.0, k)
        angle = rng.uniform(0, np.pi, k)
        amp = np.tan(np.deg2rad(0.4 * slope_deg / k)) * wavelength / (2 * np.pi)
        kk = 2 * np.pi / wavelength
        waves = np.column_stack([amp, kk * np.cos(angle), kk * np.sin(angle), rng.uniform(0, 2 * np.pi, k)])
        h = rng.uniform(0.05, bump_m, n_bumps) * rng.choice([1.0, 1.0, 1.0, -0.5], n_bumps)
        bumps = np.column_stack(
            [
                h,
                rng.uniform(-2.2, 2.2, n_bumps),
                rng.uniform(1.0, 4.5, n_bumps),
                rng.uniform(0.15, 0.4, n_bumps),
            ]
        )
        return cls(float(sx), float(sy), waves, bumps)

    @classmethod
    def flat(cls, sy: float = 0.0) -> AnalyticTerrain:
        """A plane (flat, or sloped along Y only): no relief along Y to match against."""
        return cls(0.0, sy, np.zeros((0, 4)), np.zeros((0, 4)))

    def z(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Height at (x, y), broadcasting."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        out = self.sx * x + self.sy * y
        for a, kx, ky, ph in self.waves:
            out = out + a * np.sin(kx * x + ky * y + ph)
        for h, x0, y0, sg in self.bumps:
            out = out + h * np.exp(-((x - x0) ** 2 + (y - y0) ** 2) / (2 * sg * sg))
        return out

    @cached_property
    def bounds(self) -> tuple[float, float]:
        """Lowest and highest height over the area a scan can see (with margin)."""
        g = np.linspace(-15, 15, 121)
        zz = self.z(g[:, None], g[None, :])
        return float(zz.min()) - 0.05, float(zz.max()) + 0.05


def rot(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """level_from_rover = Rz(yaw) Rx(pitch) Ry(roll) (docs/conventions.md)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    ry = np.array([[cr, 0, sr], [0, 1, 0], [-sr, 0, cr]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ rx @ ry


@dataclass(frozen=True)
class TruePose:
    """Rover pose in the world: front-wheel contact centre and attitude."""

    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float

    @property
    def position(self) -> np.ndarray:
        """Origin as an array."""
        return np.array([self.x, self.y, self.z])


def pose_on(terrain: AnalyticTerrain, x: float, y: float, yaw: float = 0.0) -> TruePose:
    """Rover standing on the terrain with its front-wheel contact centre at (x, y)."""
    fwd = np.array([-np.sin(yaw), np.cos(yaw)])
    right = np.array([np.cos(yaw), np.sin(yaw)])
    z0 = float(terrain.z(x, y))
    rear = np.array([x, y]) - WHEEL_BASE_M * fwd
    pitch = np.arctan2(z0 - float(terrain.z(*rear)), WHEEL_BASE_M)
    left = np.array([x, y]) - 0.5 * TREAD_M * right
    rgt = np.array([x, y]) + 0.5 * TREAD_M * right
    roll = np.arctan2(float(terrain.z(*left)) - float(terrain.z(*rgt)), TREAD_M)
    return TruePose(x, y, z0, float(roll), float(pitch), yaw)


def beam_geometry(tilt_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Pan centre c (3,) and unit beams u (761, 3) in the rover frame."""
    d0 = np.array([0.0, np.sin(tilt_rad), -np.cos(tilt_rad)])
    c = MOUNT_M + L_GAP_M * d0
    u = np.cos(PAN_RAD)[:, None] * d0[None, :] - np.sin(PAN_RAD)[:, None] * np.array([1.0, 0.0, 0.0])
    return c, u


def cast(
    terrain: AnalyticTerrain, pose: TruePose, tilt_rad: float, velocity: np.ndarray | None = None,
    r_max: float = 15.0,
) -> np.ndarray:
    """True ranges (761,) in metres, NaN for no echo; step k is cast from the pose moved by velocity*k*dt."""
    c, u = beam_geometry(tilt_rad)
    rm = rot(pose.roll, pose.pitch, pose.yaw)
    org = pose.position + rm @ c
    dirs = u @ rm.T
    origins = np.repeat(org[None, :], LRF_STEPS, axis=0)
    if velocity is not None:
        origins = origins + np.outer(np.arange(LRF_STEPS) * LRF_STEP_S, velocity)
    zlo, zhi = terrain.bounds
    uz = np.where(np.abs(dirs[:, 2]) < 1e-9, -1e-9, dirs[:, 2])
    t_a = np.clip((zhi - origins[:, 2]) / uz, 0.0, r_max)
    t_b = np.clip((zlo - origins[:, 2]) / uz, 0.0, r_max)
    t0, t1 = np.minimum(t_a, t_b), np.maximum(t_a, t_b)
    t0 = np.where(dirs[:, 2] < 0, np.maximum(t0, 0.02), 0.02)
    t1 = np.where(dirs[:, 2] < 0, t1, r_max)
    n = 40
    ts = t0[:, None] + (t1 - t0)[:, None] * np.linspace(0.0, 1.0, n)[None, :]
    f = _above(terrain, origins, dirs, ts)
    below = f <= 0
    hit = below.any(axis=1) & ~below[:, 0]
    k = np.argmax(below, axis=1)
    rows = np.arange(LRF_STEPS)
    lo = ts[rows, np.maximum(k - 1, 0)]
    hi = ts[rows, k]
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        fm = _above(terrain, origins, dirs, mid[:, None])[:, 0]
        lo = np.where(fm > 0, mid, lo)
        hi = np.where(fm > 0, hi, mid)
    return np.where(hit, 0.5 * (lo + hi), np.nan)


def _above(terrain: AnalyticTerrain, origins: np.ndarray, dirs: np.ndarray, ts: np.ndarray) -> np.ndarray:
    """Height of the ray above the terrain at parameters ts (rays, samples)."""
    p = origins[:, None, :] + ts[:, :, None] * dirs[:, None, :]
    return p[..., 2] - terrain.z(p[..., 0], p[..., 1])


def level_points_from_ranges(ranges_m: np.ndarray, tilt_rad: float, roll: float, pitch: float,
                             yaw: float) -> np.ndarray:
    """Measured ranges to points in the level frame for the given (estimated) attitude."""
    c, u = beam_geometry(tilt_rad)
    p_rover = c[None, :] + ranges_m[:, None] * u
    return p_rover @ rot(roll, pitch, yaw).T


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
    return [scan_line(terrain, pose, t, rng, sensor, t_s=0.05 * i) for i, t in enumerate(tilts)]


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
