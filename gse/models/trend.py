"""The stuck-risk trend (plain Python + numpy): slip slope and the projected time to the stuck threshold.

How it is computed:
1. Take the slip estimates of the last ``window_s`` seconds of onboard time (at least
   ``min_points`` of them).
2. Fit s(t) = a + b (t - t_now) by weighted least squares, weights 1 / sigma^2 from the sigma
   the rover sends with each slip (floored at ``sigma_floor``, so one over-confident value cannot
   dominate). The parameter covariance is the unscaled one, multiplied by the reduced chi-square
   when the scatter is larger than the sigmas claim (never made smaller).
3. The slip is rising only when b exceeds ``k_sigma`` times its standard error. Then the
   projected time to stuck is t* = (s_stuck - a) / b, and its standard error is propagated to
   first order: var t* = (var a + t*^2 var b + 2 t* cov ab) / b^2.
4. A fitted slip already at or above the stuck threshold gives t* = 0. A flat or falling slip
   gives no projection (None): the rover is not heading for stuck on this trend.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimator.validation import Validated, integer, number


@dataclass(frozen=True)
class TrendConfig(Validated):
    """The fit's window, minimum points, sigma floor and the significance needed to call it rising."""

    window_s: float = number(5.0, 0.0, None, lo_open=True, doc="onboard seconds of slip fitted")
    min_points: int = integer(5, 3, doc="slip estimates needed for a fit")
    sigma_floor: float = number(0.005, 0.0, None, lo_open=True, doc="smallest sigma a slip is weighted by")
    k_sigma: float = number(2.0, 0.0, None, lo_open=True, doc="standard errors the slope must pass to rise")


@dataclass(frozen=True)
class Trend:
    """The fit at t_now: slip and slope with their standard errors, and the projection to stuck."""

    t_now_s: float
    slip: float
    slip_sigma: float
    slope_per_s: float
    slope_sigma_per_s: float
    n_points: int
    time_to_stuck_s: float | None
    time_to_stuck_sigma_s: float | None

    @property
    def rising(self) -> bool:
        """True when a projection to stuck exists (the slope is significantly positive, or already stuck)."""
        return self.time_to_stuck_s is not None


def fit_trend(t_s: np.ndarray, slip: np.ndarray, sigma: np.ndarray, stuck_threshold: float,
              config: TrendConfig | None = None) -> Trend | None:
    """The trend over the window ending at the latest time; None with too few finite points."""
    cfg = config or TrendConfig()
    t_s, slip, sigma = (np.asarray(a, dtype=float) for a in (t_s, slip, sigma))
    if not (t_s.shape == slip.shape == sigma.shape):
        raise ValueError(f"trend inputs differ in shape: t {t_s.shape}, slip {slip.shape}, "
                         f"sigma {sigma.shape}")
    ok = np.isfinite(t_s) & np.isfinite(slip)
    if ok.sum() < cfg.min_points:
        return None
    t_now = float(t_s[ok].max())
    ok &= t_s >= t_now - cfg.window_s
    if ok.sum() < cfg.min_points:
        return None
    x, y = t_s[ok] - t_now, slip[ok]
    sig = np.where(np.isfinite(sigma[ok]), np.maximum(sigma[ok], cfg.sigma_floor), cfg.sigma_floor)
    if np.ptp(x) <= 0:
        return None
    (b, a), cov = np.polyfit(x, y, 1, w=1.0 / sig, cov="unscaled")
    dof = len(x) - 2
    chi2 = float(np.sum(((y - (a + b * x)) / sig) ** 2))
    if dof > 0 and chi2 / dof > 1.0:
        cov = cov * (chi2 / dof)
    var_b, var_a, cov_ab = float(cov[0, 0]), float(cov[1, 1]), float(cov[0, 1])
    tts, tts_sigma = _projection(float(a), float(b), var_a, var_b, cov_ab, stuck_threshold, cfg.k_sigma)
    return Trend(t_now, float(a), math.sqrt(var_a), float(b), math.sqrt(var_b), len(x), tts, tts_sigma)


def _projection(a: float, b: float, var_a: float, var_b: float, cov_ab: float, threshold: float,
                k_sigma: float) -> tuple[float | None, float | None]:
    if a >= threshold:
        return 0.0, math.sqrt(var_a) / b if b > 0 else None
    if not b > k_sigma * math.sqrt(var_b):
        return None, None
    t_star = (threshold - a) / b
    var = (var_a + t_star**2 * var_b + 2.0 * t_star * cov_ab) / b**2
    return t_star, math.sqrt(max(var, 0.0))


class LevelClock:
    """The current stuck-risk level and the onboard time it was entered."""

    def __init__(self) -> None:
        self.level = 0
        self.entered_t_s = math.nan
        self.last_t_s = math.nan

    def update(self, t_s: float, level: int) -> None:
        """A level seen at onboard time t_s (from a state packet or an alarm event)."""
        if level != self.level or not math.isfinite(self.entered_t_s):
            self.level, self.entered_t_s = int(level), t_s
        self.last_t_s = max(t_s, self.last_t_s) if math.isfinite(self.last_t_s) else t_s

    def since_s(self) -> float:
        """Onboard seconds since the level was entered (NaN before any packet)."""
        return self.last_t_s - self.entered_t_s
