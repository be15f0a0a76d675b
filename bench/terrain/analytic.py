"""An analytic terrain and an exact, vectorised LRF ray caster (no PyBullet, no estimator geometry).

A second, fast world beside the PyBullet bench: the slip stage's tests, the section-5 reproductions
and the matching benchmarks need many terrains quickly; the PyBullet bench is the reference wherever
its run time allows. The lines the estimator receives from it are made in
scenarios.runners.synthetic_lines.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from bench.rotations import attitude_matrix
from bench.rover.dims import TREAD_M, WHEEL_BASE_M
from estimator.protocols.samples import LRF_FRONT_STEP, LRF_STEP_RAD, LRF_STEP_S, LRF_STEPS

MOUNT_M = np.array([0.0, 0.0, 1.48])
"""The tilt axis above the front-wheel contact centre (as bench.sensors.lrf.LrfModelConfig.mount_height_m)."""
L_GAP_M = 0.1015
"""Tilt axis to the range origin (as bench.sensors.lrf.LrfModelConfig.l_gap_m)."""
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

    def z(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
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
    rm = attitude_matrix(pose.roll, pose.pitch, pose.yaw)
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
