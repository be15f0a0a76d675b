"""Mapping a scan line onto the reference map (paper section 5.3): shared types, checks and the registry."""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, fields

import numpy as np

from estimator.errors import ConfigError, NoEstimate
from estimator.slip.refmap import LevelLine, ReferenceMap

MOUNT_HEIGHT_M = 1.48
"""Height of the tilt axis above the front-wheel contact centre."""


@dataclass(frozen=True)
class TravelEstimate:
    """Rover position along Y (y_m, standing-map frame), travel d_m by eq. 3 and std sigma_m of y_m."""

    t_s: float
    y_m: float
    d_m: float
    sigma_m: float
    valid: bool
    reason: str = ""
    z_m: float = math.nan

    @classmethod
    def invalid(cls, t_s: float, reason: str) -> TravelEstimate:
        """A flagged no-estimate: NaN numbers and the reason."""
        return cls(t_s, math.nan, math.nan, math.nan, False, reason)


@dataclass(frozen=True)
class MatchPrior:
    """What is known before matching: previous position (x, y, z) and the commanded travel since then."""

    y_m: float
    d_cmd_m: float
    x_m: float = 0.0
    z_m: float = 0.0


@dataclass(frozen=True)
class MatchConfig:
    """Settings common to the matchers."""

    n_features: int = 10
    features: str = "F1"
    attitude_error_deg: float = 1.0
    tilt_error_deg: float = 0.1
    prior_error_m: float = 0.0
    min_points: int = 40
    min_coverage: float = 0.5
    step_m: float = 0.002
    limit_m: float = 30.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "features":
                continue
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"MatchConfig.{f.name}={v!r}: must be a finite number >= 0")
        if self.n_features < 2 or self.n_features % 2 or not isinstance(self.n_features, int):
            raise ConfigError(f"MatchConfig.n_features={self.n_features!r}: must be an even integer >= 2")
        if not 0 < self.min_coverage <= 1:
            raise ConfigError(f"MatchConfig.min_coverage={self.min_coverage!r}: must be in (0, 1]")
        if self.step_m <= 0 or self.min_points < 3:
            raise ConfigError("MatchConfig.step_m must be > 0 and min_points >= 3")


def search_margin_m(points: np.ndarray, error_rad: float) -> float:
    """Y shift of the ground hit for an angle error at the line's median distance: (H^2 + D^2) / H * error."""
    d = float(np.median(np.hypot(points[:, 0], points[:, 1])))
    h = MOUNT_HEIGHT_M
    return (h * h + d * d) / h * error_rad


def search_range(points: np.ndarray, prior: MatchPrior, config: MatchConfig) -> tuple[float, float]:
    """Delta'_y: full slip (previous Y) to no slip (+ commanded), widened by sensor and prior errors."""
    err = np.deg2rad(config.attitude_error_deg + config.tilt_error_deg)
    m = search_margin_m(points, err) + config.prior_error_m
    lo, hi = sorted((prior.y_m, prior.y_m + prior.d_cmd_m))
    return lo - m, hi + m


def valid_points(line: LevelLine, config: MatchConfig) -> np.ndarray:
    """The line's echo points; raises NoEstimate for bad input."""
    if not line.attitude_steady:
        raise NoEstimate("attitude changed during the rotation")
    scalars = (line.t_s, line.tilt_rad, line.roll_rad, line.pitch_rad, line.yaw_rad)
    if not all(math.isfinite(v) for v in scalars):
        raise NoEstimate("non-finite time, tilt or attitude")
    p = np.asarray(line.points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise NoEstimate(f"points must be (N, 3), got {p.shape}")
    if np.isinf(p).any() or (np.abs(np.nan_to_num(p)) > config.limit_m).any():
        raise NoEstimate(f"points out of range (beyond {config.limit_m} m or infinite)")
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) < config.min_points:
        raise NoEstimate(f"too few valid points: {len(p)} < {config.min_points}")
    return p


def check_coverage(points: np.ndarray, refmap: ReferenceMap, prior: MatchPrior, config: MatchConfig) -> None:
    """Raise NoEstimate when the reference map covers too little of the line at the prior position."""
    frac = float(refmap.covers(points[:, 0] + prior.x_m, points[:, 1] + prior.y_m).mean())
    if frac < config.min_coverage:
        raise NoEstimate(f"reference map does not cover the line ({frac:.0%} < {config.min_coverage:.0%})")


class Matcher:
    """Base matcher: ``match`` owns validation and eq. 3; a method writes only ``_locate``."""

    name = "base"

    def __init__(self, config: MatchConfig | None = None) -> None:
        self.config = config or MatchConfig()

    def match(self, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior) -> TravelEstimate:
        """Position and travel of the rover when ``line`` was taken, or a flagged no-estimate."""
        try:
            pts = valid_points(line, self.config)
            check_coverage(pts, refmap, prior, self.config)
            y, sigma, z = self._locate(pts, line, refmap, prior)
        except NoEstimate as exc:
            return TravelEstimate.invalid(line.t_s, exc.reason)
        if not (math.isfinite(y) and math.isfinite(sigma)):
            return TravelEstimate.invalid(line.t_s, "matching produced no finite position")
        d = (y - prior.y_m) / math.cos(line.pitch_rad)
        return TravelEstimate(line.t_s, y, d, sigma, True, "", z)

    def _locate(self, pts: np.ndarray, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior):
        """Return (y_m, sigma_m, z_m) or raise NoEstimate."""
        raise NotImplementedError


MATCHERS = {
    "M1": "estimator.slip.matchers.paper:FeatureCrossingMatcher",
    "M2": "estimator.slip.matchers.paper:FeatureShiftMatcher",
    "dense": "estimator.slip.matchers.dense:DenseMatcher",
}
"""Matchers by name, imported lazily."""


def get_matcher(name: str, config=None) -> Matcher:
    """A matcher instance by registry name."""
    try:
        target = MATCHERS[name]
    except KeyError:
        raise ConfigError(f"unknown matcher {name!r}; valid: {sorted(MATCHERS)}") from None
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)(config)
