"""The terrain generators: flat, undulating (paper 3.2), sandbox and exp1_ramp (paper section 4)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter

from bench.rover.dims import TREAD_M, WHEEL_BASE_M, WHEEL_RADIUS_M
from bench.terrain.heightfield import (
    GridParams,
    Terrain,
    make_grid,
    max_slope_deg,
    register_terrain,
)
from estimator.errors import ConfigError
from estimator.validation import Problem, custom, integer, number, number_pair

SANDBOX_M = (-1.6, 1.1, 0.9, 3.6)
"""Sand box (x_min, x_max, y_min, y_max) of the experiments of section 4."""
ROCK_REGION_M = (-2.0, 2.0, 1.0, 5.0)
"""Where the undulating terrain's protrusions lie (the region the LRF sees)."""
LANE_M = (-0.5, 0.5, -10.0, 2.0)
"""Wheel lanes kept free of protrusions for the first 2 m."""
BOARD_X_M = (0.17, 0.37)
"""|X| span of each front-wheel board of Experiment 1 (the wheel tracks only)."""


@dataclass(frozen=True)
class FlatParams(GridParams):
    """Level ground: only the grid."""


@register_terrain("flat", FlatParams)
def flat(seed: int, p: FlatParams) -> Terrain:
    """Level ground z = 0."""
    xs, ys = make_grid(p.resolution_m, p.extent_m)
    return Terrain("flat", seed, xs, ys, np.zeros((len(ys), len(xs))), params=dataclasses.asdict(p))


def _undulation(rng: np.random.Generator, X: np.ndarray, Y: np.ndarray, n_waves: int = 24) -> np.ndarray:
    """Smooth random undulation: a sum of plane waves 1.5..6 m long, amplitude growing with length."""
    lam = rng.uniform(1.5, 6.0, n_waves)
    ang = rng.uniform(0, np.pi, n_waves)
    phase = rng.uniform(0, 2 * np.pi, n_waves)
    amp = lam * rng.uniform(0.5, 1.0, n_waves)
    z = np.zeros_like(X)
    for k in range(n_waves):
        kx, ky = 2 * np.pi / lam[k] * np.cos(ang[k]), 2 * np.pi / lam[k] * np.sin(ang[k])
        z += amp[k] * np.cos(kx * X + ky * Y + phase[k])
    return z


def _place_rocks(rng: np.random.Generator, n: int, radius_m: tuple, height_m: tuple,
                 res: float, x0: float, y0: float) -> np.ndarray:
    """Rock centres snapped to grid nodes, out of the lanes and of each other: rows x, y, height, radius."""
    rocks: list[tuple[float, float, float, float]] = []
    for _ in range(2000 * max(n, 1)):
        if len(rocks) == n:
            break
        rad = rng.uniform(*radius_m)
        x = x0 + res * round((rng.uniform(ROCK_REGION_M[0] + rad, ROCK_REGION_M[1] - rad) - x0) / res)
        y = y0 + res * round((rng.uniform(ROCK_REGION_M[2] + rad, ROCK_REGION_M[3] - rad) - y0) / res)
        in_lane = abs(x) < LANE_M[1] + rad and y < LANE_M[3] + rad
        overlaps = any(np.hypot(x - q[0], y - q[1]) < rad + q[3] + 0.05 for q in rocks)
        if not (in_lane or overlaps):
            rocks.append((x, y, rng.uniform(*height_m), rad))
    if len(rocks) < n:
        raise ConfigError(f"terrain: could not place n_rocks={n} rocks of radius_m {radius_m} in the region")
    return np.array(rocks).reshape(-1, 4)


_HEIGHTS, _RADII = number_pair(0.01, 1.0), number_pair(0.03, 1.0)


@dataclass(frozen=True)
class UndulatingParams(GridParams):
    """Random undulation of bounded slope plus rocks in the LRF's region (paper 3.2)."""

    max_slope_deg: float = number(5.0, 0.0, 30.0, doc="steepest slope of the undulation")
    n_rocks: int = integer(6, 0, 50, doc="protrusions in the LRF's region")
    rock_height_m: tuple = custom((0.1, 0.3), _HEIGHTS[0], schema=_HEIGHTS[1], doc="[min, max] rock height")
    rock_radius_m: tuple = custom((0.1, 0.25), _RADII[0], schema=_RADII[1], doc="[min, max] rock radius")


@register_terrain("undulating", UndulatingParams)
def undulating(seed: int, p: UndulatingParams) -> Terrain:
    """Random undulation of slope at most ``max_slope_deg`` plus rocks in the LRF's region."""
    slope_max, n_rocks, heights, radii = p.max_slope_deg, p.n_rocks, p.rock_height_m, p.rock_radius_m
    resolution_m = p.resolution_m
    xs, ys = make_grid(resolution_m, p.extent_m)
    X, Y = np.meshgrid(xs, ys)
    rng = np.random.default_rng(seed)
    base = _undulation(rng, X, Y)
    measured = np.tan(np.radians(max_slope_deg_of(base, resolution_m)))
    base *= 0.98 * np.tan(np.radians(slope_max)) / measured if measured > 0 else 0.0
    base -= base[np.abs(ys).argmin(), np.abs(xs).argmin()]
    rocks = _place_rocks(rng, n_rocks, radii, heights, resolution_m, xs[0], ys[0])
    bumps = np.zeros_like(base)
    for x, y, h, rad in rocks:
        d = np.clip(1.0 - ((X - x) ** 2 + (Y - y) ** 2) / rad**2, 0.0, None)
        bumps = np.maximum(bumps, h * d**0.6)
    return Terrain("undulating", seed, xs, ys, base + bumps, params=dataclasses.asdict(p),
                   features={"base_z": base, "protrusions": rocks})


max_slope_deg_of = max_slope_deg


def _box_window(X: np.ndarray, Y: np.ndarray, box: tuple, taper_m: float) -> np.ndarray:
    """1 inside the box, falling smoothly to 0 over ``taper_m`` at its edges, 0 outside."""
    d = np.minimum.reduce([X - box[0], box[1] - X, Y - box[2], box[3] - Y])
    t = np.clip(d / taper_m, 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _sand(rng: np.random.Generator, X: np.ndarray, Y: np.ndarray, res: float, roughness_m: float,
          ripple_m: float, n_mounds: int, mound_m: float) -> np.ndarray:
    """Sand surface: fine roughness, ripples, mounds and hollows (before the box window)."""
    noise = gaussian_filter(rng.standard_normal(X.shape), sigma=0.04 / res)
    z = roughness_m * noise / noise.std()
    lam, ang, ph = rng.uniform(0.15, 0.3), rng.uniform(0, np.pi), rng.uniform(0, 2 * np.pi)
    z += ripple_m * np.sin(2 * np.pi * (X * np.cos(ang) + Y * np.sin(ang)) / lam + ph)
    for _ in range(n_mounds):
        cx = rng.uniform(SANDBOX_M[0] + 0.3, SANDBOX_M[1] - 0.3)
        cy = rng.uniform(SANDBOX_M[2] + 0.3, SANDBOX_M[3] - 0.3)
        amp = rng.choice([-1.0, 1.0]) * rng.uniform(0.4, 1.0) * mound_m
        sig = rng.uniform(0.12, 0.3)
        z += amp * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * sig**2))
    return z


@dataclass(frozen=True)
class SandboxParams(GridParams):
    """A rough sand box on a level floor (the experiments of section 4)."""

    roughness_m: float = number(0.008, 0.0, 0.05, doc="std of the fine roughness")
    ripple_m: float = number(0.005, 0.0, 0.05, doc="ripple amplitude")
    n_mounds: int = integer(6, 0, 30, doc="mounds and hollows")
    mound_m: float = number(0.1, 0.0, 0.3, doc="largest mound height")


@register_terrain("sandbox", SandboxParams)
def sandbox(seed: int, p: SandboxParams) -> Terrain:
    """Level floor with a rough sand box X -1.6..1.1, Y 0.9..3.6 ahead of the rover's lane."""
    xs, ys = make_grid(p.resolution_m, p.extent_m)
    X, Y = np.meshgrid(xs, ys)
    rng = np.random.default_rng(seed)
    sand = _sand(rng, X, Y, p.resolution_m, p.roughness_m, p.ripple_m, p.n_mounds, p.mound_m)
    z = sand * _box_window(X, Y, SANDBOX_M, taper_m=0.08)
    return Terrain("sandbox", seed, xs, ys, z, params=dataclasses.asdict(p),
                   features={"sandbox_m": SANDBOX_M})


def ramp_board(start_pitch_deg: float, end_pitch_deg: float, travel_m: float) -> dict[str, float]:
    """Plane under the front wheels that pitches the rover from start to end over ``travel_m``.

    The rear wheel centres stay at height r on the floor and advance ``travel_m``; the front wheel
    centres sit at r + L sin(pitch), and a wheel of radius r on a plane of slope a has its centre
    r / cos(a) above the plane. The rover frame origin starts at y = 0 (front contact centre).
    """
    L, r = WHEEL_BASE_M, WHEEL_RADIUS_M
    th0, th1 = np.radians(start_pitch_deg), np.radians(end_pitch_deg)
    yh0 = -r * np.sin(th0)
    dy = travel_m + L * (np.cos(th1) - np.cos(th0))
    slope = L * (np.sin(th1) - np.sin(th0)) / dy
    alpha = np.arctan(slope)
    z_at_0 = r + L * np.sin(th0) - slope * yh0 - r / np.cos(alpha)
    contact0 = yh0 + r * np.sin(alpha)
    return {"slope": float(slope), "z_at_y0_m": float(z_at_0), "y_start_m": float(contact0 - 0.05),
            "y_end_m": float(contact0 + dy + 0.1)}


@dataclass(frozen=True)
class Exp1RampParams(SandboxParams):
    """The sand box plus a board under each front wheel that pitches the rover (Experiment 1)."""

    start_pitch_deg: float = number(9.5, 0.0, 20.0, doc="rover pitch at the start of the board")
    end_pitch_deg: float = number(11.0, 0.0, 25.0, doc="rover pitch after travel_m (>= start_pitch_deg)")
    travel_m: float = number(0.2, 0.01, 0.6, doc="travel over which the pitch changes")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The pitch grows along the board (within these ranges the board ends before the sand box)."""
        th0, th1 = values["start_pitch_deg"], values["end_pitch_deg"]
        if th1 < th0:
            return [("end_pitch_deg", f"{th1!r}: must be >= start_pitch_deg ({th0!r})")]
        return []


@register_terrain("exp1_ramp", Exp1RampParams)
def exp1_ramp(seed: int, p: Exp1RampParams) -> Terrain:
    """The sandbox plus a sloped board under each front wheel's track (Experiment 1, pitch only)."""
    sand = {f.name: getattr(p, f.name) for f in dataclasses.fields(SandboxParams)}
    base = sandbox(seed, SandboxParams(**sand))
    board = ramp_board(p.start_pitch_deg, p.end_pitch_deg, p.travel_m)
    X, Y = np.meshgrid(base.xs, base.ys)
    on = (np.abs(X) >= BOARD_X_M[0]) & (np.abs(X) <= BOARD_X_M[1])
    on &= (board["y_start_m"] <= Y) & (board["y_end_m"] >= Y)
    z = np.where(on, np.maximum(base.z, board["z_at_y0_m"] + board["slope"] * Y), base.z)
    features = {**base.features, "board": board, "board_x_m": BOARD_X_M, "tread_m": TREAD_M}
    return Terrain("exp1_ramp", seed, base.xs, base.ys, z, params=dataclasses.asdict(p), features=features)
