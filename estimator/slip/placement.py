"""Slip-aware mapping: each moving line placed along the track by the matcher's positions around it.

The matcher measures every line's position against the standing map (a few mm); the slip filter's
position follows its slip model between them and, after a jump of the slip, lags by the slip error
times the speed (0.5 of slip error at 5 cm/s is 25 mm/s of drift until the jump is found). The map
therefore takes each line's position from a robust weighted straight-line fit of the matcher's
positions over ``half_window_s`` either side of the line (weights 1 / (sigma^2 + floor^2), Huber
reweighting): the line waits that long for the later lines (a fixed lag, 0.5 s by default).
A line with fewer than ``min_lines`` estimates in its window keeps the filter's position (or, before
the filter starts, the odometry's). Each placed line carries its position's std (``travel_sigma_m``).

The height follows the placed track: wheel odometry climbs by sin(pitch) x the commanded travel, slip
included, so a slipping rover on a slope is lifted by what it did not travel (up to 19 mm measured at
5 cm/s). The placer integrates the height as tan(pitch) x the placed travel from line to line instead,
from the odometry's height at the first moving line.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from estimator.mapping.odometry import Pose
from estimator.mapping.pipeline import LineResult
from estimator.slip.travel import TravelRecord
from estimator.validation import Validated, integer, number


@dataclass(frozen=True)
class PlacementConfig(Validated):
    """The map placement's window (s either side of a line), sigma floor (m), Huber k and minimum lines."""

    half_window_s: float = number(0.5, 0.0, 5.0, lo_open=True)
    sigma_floor_m: float = number(0.002, 0.0, None, lo_open=True)
    huber_k: float = number(2.5, 0.0, None, lo_open=True)
    min_lines: int = integer(3, 2)


def track_fit(t_s: np.ndarray, y_m: np.ndarray, sigma_m: np.ndarray, t0_s: float,
              config: PlacementConfig, iterations: int = 3) -> tuple[float, float] | None:
    """Position at t0_s and its std: a Huber-weighted straight line through (t, y, sigma); None if too few."""
    ok = np.isfinite(t_s) & np.isfinite(y_m) & np.isfinite(sigma_m)
    if ok.sum() < config.min_lines:
        return None
    dt, y = t_s[ok] - t0_s, y_m[ok]
    w0 = 1.0 / (sigma_m[ok] ** 2 + config.sigma_floor_m**2)
    a = np.stack([np.ones_like(dt), dt], axis=1)
    w = w0
    for _ in range(iterations):
        normal = a.T @ (a * w[:, None])
        if np.linalg.cond(normal) > 1e12:
            return None
        coef = np.linalg.solve(normal, a.T @ (w * y))
        r = np.abs(y - a @ coef) * np.sqrt(w0)
        w = w0 * np.minimum(1.0, config.huber_k / np.maximum(r, 1e-12))
    cov = np.linalg.inv(a.T @ (a * w[:, None]))
    return float(coef[0]), float(math.sqrt(max(cov[0, 0], 0.0)))


def along_track_m(result: LineResult, origin: np.ndarray) -> float:
    """The line's position along its heading in the map frame (about ``origin``)."""
    pos = np.asarray(result.pose.position, dtype=float) - np.asarray(origin, dtype=float)
    return float(pos @ np.array([-math.sin(result.pose.yaw), math.cos(result.pose.yaw), 0.0]))


def placed_at(result: LineResult, y_m: float, sigma_m: float, origin: np.ndarray,
              z_m: float | None = None) -> LineResult:
    """The line's pose moved along its heading so that its position along the track (map frame) is y_m.

    ``z_m``: also moved up or down to this height (start-level frame); None keeps the odometry's. The
    points go with the pose (they are kept about it).
    """
    pos = np.asarray(result.pose.position, dtype=float)
    ahead = np.array([-math.sin(result.pose.yaw), math.cos(result.pose.yaw), 0.0])
    shift = (y_m - along_track_m(result, origin)) * ahead
    if z_m is not None:
        shift[2] = z_m - pos[2]
    x, y, z = (float(v) for v in pos + shift)
    pose = Pose(result.pose.t_s, (x, y, z), result.pose.yaw, result.pose.travel_m)
    return dataclasses.replace(result, pose=pose, travel_sigma_m=float(sigma_m))


class LinePlacer:
    """Moving lines in (with their travel records), placed lines out once their window is complete."""

    def __init__(self, origin: np.ndarray, config: PlacementConfig | None = None) -> None:
        self.origin = np.asarray(origin, dtype=float)
        self.config = config or PlacementConfig()
        self._waiting: deque[tuple[LineResult, TravelRecord]] = deque()
        self._seen: deque[tuple[float, float, float]] = deque()
        self.stats = {"fitted": 0, "filter": 0, "odometry": 0}
        self._last: tuple[float, float] | None = None
        """(position along the track, height) of the last placed line."""

    def add(self, result: LineResult, rec: TravelRecord) -> list[LineResult]:
        """One moving line and its record; the lines whose window is now complete, placed, in order."""
        est = rec.travel
        y, s = (est.y_m, est.sigma_m) if est.valid else (math.nan, math.nan)
        self._seen.append((rec.t_s, y, s))
        self._waiting.append((result, rec))
        out = []
        while self._waiting and self._waiting[0][1].t_s + self.config.half_window_s < rec.t_s:
            out.append(self._place(*self._waiting.popleft()))
        return out

    def flush(self) -> list[LineResult]:
        """Place every line still waiting (the end of the moving sweep)."""
        out = [self._place(*item) for item in self._waiting]
        self._waiting.clear()
        return out

    @property
    def waiting(self) -> int:
        """Lines waiting for the later lines of their window."""
        return len(self._waiting)

    def _place(self, result: LineResult, rec: TravelRecord) -> LineResult:
        """Place one line by the fit over its window, else the filter's position, else leave it."""
        h = self.config.half_window_s
        while self._seen and self._seen[0][0] < rec.t_s - h:
            self._seen.popleft()
        win = np.array([row for row in self._seen if row[0] <= rec.t_s + h], dtype=float).reshape(-1, 3)
        fit = track_fit(win[:, 0], win[:, 1], win[:, 2], rec.t_s, self.config)
        if fit is not None:
            self.stats["fitted"] += 1
            y, sigma = fit
        elif math.isfinite(rec.slip.travel_m):
            self.stats["filter"] += 1
            y, sigma = rec.slip.travel_m, (rec.travel.sigma_m if rec.travel.valid else math.nan)
        else:
            self.stats["odometry"] += 1
            y, sigma = along_track_m(result, self.origin), math.nan
        z = float(result.pose.position[2])
        if self._last is not None:
            z = self._last[1] + math.tan(result.attitude.pitch) * (y - self._last[0])
        self._last = (y, z)
        return placed_at(result, y, sigma, self.origin, z)


def place_all(pairs: list[tuple[LineResult, TravelRecord]], origin: np.ndarray,
              config: PlacementConfig | None = None) -> list[LineResult]:
    """Every moving line placed (in time order), as the onboard program places them one by one."""
    placer = LinePlacer(origin, config)
    out = [line for result, rec in pairs for line in placer.add(result, rec)]
    return out + placer.flush()
