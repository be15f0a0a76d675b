"""Mapping a scan line onto the reference map (paper section 5.3): shared types, checks and the registry."""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np

from estimator.constants import LRF_MOUNT_HEIGHT_M
from estimator.errors import ConfigError, NoEstimate
from estimator.slip.reference.refmap import LevelLine, ReferenceMap
from estimator.slip.travel_estimate import AttitudeFit, TravelEstimate
from estimator.validation import Validated, integer, number


@dataclass(frozen=True)
class MatchPrior:
    """What is known before matching: previous position (x, y, z) and the commanded travel since then."""

    y_m: float
    d_cmd_m: float
    x_m: float = 0.0
    z_m: float = 0.0


@dataclass(frozen=True)
class MatchConfig(Validated):
    """Settings every matcher has: the sensor errors that widen the search and the input checks.

    Each matcher's own config (``FeatureMatchConfig`` of the paper's M-1/M-2, ``DenseConfig``)
    extends this one, so every common default is declared here once.
    """

    attitude_error_deg: float = number(1.0, 0.0, None, doc="attitude sensor error that widens the search")
    tilt_error_deg: float = number(0.1, 0.0, None, doc="tilt angle error that widens the search")
    prior_error_m: float = number(0.0, 0.0, None)
    """How far off the prior position may be: widens the search on both sides."""
    min_points: int = integer(40, 3, doc="valid points a line needs")
    min_coverage: float = number(0.5, 0.0, 1.0, lo_open=True, doc="share of the line the map must cover")
    limit_m: float = number(30.0, 0.0, None, doc="points farther than this are not used")


ConfigT = TypeVar("ConfigT", bound=MatchConfig)
Location = tuple[float, float, float] | tuple[float, float, float, AttitudeFit | None]
"""What a matcher's ``_locate`` finds: (y_m, sigma_m, z_m), optionally with its attitude fit."""


def search_margin_m(points: np.ndarray, error_rad: float) -> float:
    """Y shift of the ground hit for an angle error at the line's median distance: (H^2 + D^2) / H * error."""
    d = float(np.median(np.hypot(points[:, 0], points[:, 1])))
    h = LRF_MOUNT_HEIGHT_M
    return (h * h + d * d) / h * error_rad


def search_range(points: np.ndarray, prior: MatchPrior, config: MatchConfig,
                 extra_m: float = 0.0) -> tuple[float, float]:
    """Delta'_y: full slip (previous Y) to no slip (+ commanded), widened by sensor and prior errors.

    ``extra_m``: a matcher's own further widening (the dense matcher's coarse margin).
    """
    err = np.deg2rad(config.attitude_error_deg + config.tilt_error_deg)
    m = search_margin_m(points, err) + config.prior_error_m + extra_m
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
    if (np.abs(p) > config.limit_m).any():  # an infinity is beyond any limit; NaN compares False
        raise NoEstimate(f"points out of range (beyond {config.limit_m} m or infinite)")
    finite: np.ndarray = p[np.isfinite(p).all(axis=1)]
    if len(finite) < config.min_points:
        raise NoEstimate(f"too few valid points: {len(finite)} < {config.min_points}")
    return finite


def check_coverage(points: np.ndarray, refmap: ReferenceMap, prior: MatchPrior, config: MatchConfig) -> None:
    """Raise NoEstimate when the reference map covers too little of the line at the prior position."""
    frac = float(refmap.covers(points[:, 0] + prior.x_m, points[:, 1] + prior.y_m).mean())
    if frac < config.min_coverage:
        raise NoEstimate(f"reference map does not cover the line ({frac:.0%} < {config.min_coverage:.0%})")


class Matcher(Generic[ConfigT]):
    """Base matcher: ``match`` owns validation and eq. 3; a method writes only ``_locate``."""

    name = "base"
    config_type: type[ConfigT]
    """The config class of this matcher (MatchConfig or a subclass with its own settings)."""

    def __init__(self, config: ConfigT | None = None) -> None:
        if config is not None and not isinstance(config, self.config_type):
            raise ConfigError(f"matcher {self.name!r} takes a {self.config_type.__name__}, "
                              f"got {type(config).__name__}")
        self.config = config or self.config_type()

    def match(self, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior) -> TravelEstimate:
        """Position and travel of the rover when ``line`` was taken, or a flagged no-estimate."""
        try:
            pts = valid_points(line, self.config)
            check_coverage(pts, refmap, prior, self.config)
            y, sigma, z, *fit = self._locate(pts, line, refmap, prior)
        except NoEstimate as exc:
            return TravelEstimate.invalid(line.t_s, exc.reason)
        if not (math.isfinite(y) and math.isfinite(sigma)):
            return TravelEstimate.invalid(line.t_s, "matching produced no finite position")
        d = (y - prior.y_m) / math.cos(line.pitch_rad)
        return TravelEstimate(line.t_s, y, d, sigma, True, "", z, fit[0] if fit else None)

    def _locate(self, pts: np.ndarray, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior) -> Location:
        """Return (y_m, sigma_m, z_m) or (y_m, sigma_m, z_m, AttitudeFit), or raise NoEstimate."""
        raise NotImplementedError


MATCHERS = {
    "M1": "estimator.slip.matchers.paper:FeatureCrossingMatcher",
    "M2": "estimator.slip.matchers.paper:FeatureShiftMatcher",
    "M2z": "estimator.slip.matchers.paper:HeightOffsetShiftMatcher",
    "dense": "estimator.slip.matchers.dense:DenseMatcher",
}
"""Matchers by name, imported lazily."""


def get_matcher(name: str, config: MatchConfig | None = None) -> Matcher[Any]:
    """A matcher instance by registry name (``config`` must be of the matcher's config type)."""
    try:
        target = MATCHERS[name]
    except KeyError:
        raise ConfigError(f"unknown matcher {name!r}; valid: {sorted(MATCHERS)}") from None
    module, cls = target.split(":")
    matcher_type: type[Matcher[Any]] = getattr(importlib.import_module(module), cls)
    return matcher_type(config)
