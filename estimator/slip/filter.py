"""Slip ratio from travel estimates (paper eq. 4 and its spline), and the project's Kalman slip filter."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import LSQUnivariateSpline

from estimator.errors import ConfigError
from estimator.slip.travel_estimate import TravelEstimate


def slip_eq4(d_m: np.ndarray, d_cmd_m: np.ndarray, n: int) -> np.ndarray:
    """Eq. 4: s_i = 1 - sum(d_k) / sum(dbar_k) over k = i-n..i; NaN for the first n lines."""
    if not isinstance(n, int) or n < 0:
        raise ConfigError(f"n={n!r}: must be an integer >= 0")
    d = np.nan_to_num(np.asarray(d_m, dtype=float))
    c = np.asarray(d_cmd_m, dtype=float)
    cd, cc = np.r_[0.0, np.cumsum(d)], np.r_[0.0, np.cumsum(c)]
    out = np.full(d.size, np.nan)
    i = np.arange(n, d.size)
    den = cc[i + 1] - cc[i - n]
    with np.errstate(invalid="ignore", divide="ignore"):
        out[i] = np.where(den > 0, 1.0 - (cd[i + 1] - cd[i - n]) / den, np.nan)
    return out


def spline_slip(t_s: np.ndarray, travel_m: np.ndarray, v_cmd_mps, knot_s: float = 2.0) -> np.ndarray:
    """The paper's smoothing: least-squares quadratic spline of the travel history; slip = 1 - v / v_cmd.

    The paper leaves the smoothing open. Its knots here are ``knot_s`` apart: FITPACK's
    smoothing-factor splines (UnivariateSpline) were measured to jump between following the noise
    (129 knots) and a single parabola (2 knots) on the bench's travel histories, so the knot spacing
    is fixed instead; it sets the trade between noise and detection delay.
    """
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(travel_m, dtype=float)
    ok = np.isfinite(t) & np.isfinite(x)
    if ok.sum() < 4 or t[ok][-1] - t[ok][0] < knot_s:
        return np.full(t.shape, np.nan)
    tk, xk = t[ok], x[ok]
    knots = np.arange(tk[0] + knot_s, tk[-1] - 0.5 * knot_s, knot_s)
    spl = LSQUnivariateSpline(tk, xk, knots, k=2)
    v_cmd = np.broadcast_to(np.asarray(v_cmd_mps, dtype=float), t.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(v_cmd > 0, 1.0 - spl.derivative()(t) / v_cmd, np.nan)


@dataclass(frozen=True)
class SlipFilterConfig:
    """Kalman filter on [travel, speed, acceleration]: white jerk noise, measurement floor, outlier gate.

    ``gate_sigma``: a measurement whose innovation exceeds gate_sigma standard deviations is rejected
    (flagged); after ``gate_max_rejects`` consecutive rejections the filter accepts again (re-locks).
    The output slip is clamped to the physical range [0, 1]; its sigma then includes the clamp distance.
    """

    jerk_noise: float = 2e-4
    sigma_floor_m: float = 0.001
    v_min_mps: float = 1e-3
    gap_reset_s: float = 2.0
    gate_sigma: float = 4.0
    gate_max_rejects: int = 10

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise ConfigError(f"SlipFilterConfig.{name}={v!r}: must be a positive finite number")
        if not isinstance(self.gate_max_rejects, int):
            raise ConfigError(f"SlipFilterConfig.gate_max_rejects={self.gate_max_rejects!r}: "
                              "must be a positive integer")


@dataclass(frozen=True)
class SlipEstimate:
    """Slip ratio with its std, the filtered speed and travel, at device time t_s."""

    t_s: float
    slip: float
    sigma: float
    v_mps: float
    travel_m: float
    valid: bool
    reason: str = ""
    slip_raw: float = math.nan
    rejected: bool = False


class SlipFilter:
    """Kalman filter fed by per-line TravelEstimates (cumulated eq. 3 travel); slip = 1 - v / v_cmd."""

    def __init__(self, config: SlipFilterConfig | None = None) -> None:
        self.config = config or SlipFilterConfig()
        self._x: np.ndarray | None = None
        self._p = np.eye(3)
        self._t = math.nan
        self._travel = 0.0
        self._rejects = 0
        self.rejected_total = 0

    def update(self, est: TravelEstimate, v_cmd_mps: float) -> SlipEstimate:
        """Feed one estimate (invalid ones only advance time) and the commanded speed; returns the slip."""
        t = est.t_s
        if est.valid:
            self._travel += est.d_m
        if self._x is None or not math.isfinite(self._t) or t - self._t > self.config.gap_reset_s:
            if not est.valid:
                return SlipEstimate(
                    t, math.nan, math.nan, math.nan, math.nan, False, "no travel estimate yet"
                )
            self._x = np.array([self._travel, v_cmd_mps, 0.0])
            v_scale = max(v_cmd_mps, self.config.v_min_mps)
            self._p = np.diag([est.sigma_m**2, (0.5 * v_scale) ** 2, (0.05 * v_scale) ** 2])
            self._t = t
            self._rejects = 0
        else:
            self._predict(t - self._t)
            self._t = t
            sigma = math.hypot(est.sigma_m, self.config.sigma_floor_m) if est.valid else math.nan
            if est.valid and not self._correct(self._travel, sigma):
                return self._output(t, v_cmd_mps, rejected=True)
        return self._output(t, v_cmd_mps)

    def _predict(self, dt: float) -> None:
        """Constant-acceleration prediction with white-jerk process noise."""
        f = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        q = self.config.jerk_noise**2 * np.array(
            [
                [dt**5 / 20, dt**4 / 8, dt**3 / 6],
                [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                [dt**3 / 6, dt**2 / 2, dt],
            ]
        )
        self._x = f @ self._x
        self._p = f @ self._p @ f.T + q

    def _correct(self, z: float, sigma: float) -> bool:
        """Position measurement update; False (state untouched) when the innovation fails the gate."""
        h = np.array([1.0, 0.0, 0.0])
        s = float(h @ self._p @ h) + sigma * sigma
        innovation = z - self._x[0]
        gated = abs(innovation) > self.config.gate_sigma * math.sqrt(s)
        if gated and self._rejects < self.config.gate_max_rejects:
            self._rejects += 1
            self.rejected_total += 1
            return False
        self._rejects = 0
        k = self._p @ h / s
        self._x = self._x + k * innovation
        self._p = self._p - np.outer(k, h @ self._p)
        return True

    def _output(self, t: float, v_cmd: float, rejected: bool = False) -> SlipEstimate:
        """Slip clamped to [0, 1] and its std (including the clamp distance) from the speed state."""
        v, sv = float(self._x[1]), math.sqrt(max(self._p[1, 1], 0.0))
        if v_cmd < self.config.v_min_mps:
            return SlipEstimate(t, math.nan, math.nan, v, float(self._x[0]), False, "commanded speed too low",
                                rejected=rejected)
        raw = 1.0 - v / v_cmd
        slip = min(max(raw, 0.0), 1.0)
        sigma = math.hypot(sv / v_cmd, raw - slip)
        reason = "travel estimate rejected as an outlier (innovation gate)" if rejected else ""
        return SlipEstimate(t, slip, sigma, v, float(self._x[0]), True, reason, raw, rejected)


def step_delay_s(
    config: SlipFilterConfig | None = None,
    v_cmd_mps: float = 0.02,
    dt_s: float = 0.05,
    sigma_m: float = 0.003,
) -> float:
    """Detection delay: time for the noise-free filter's slip to cross 0.5 after a true slip step 0 -> 1."""
    f = SlipFilter(config)
    t, x = 0.0, 0.0
    for _ in range(int(60 / dt_s)):
        f.update(TravelEstimate(t, x, v_cmd_mps * dt_s, sigma_m, True), v_cmd_mps)
        t += dt_s
        x += v_cmd_mps * dt_s
    t_step = t - dt_s
    for _ in range(int(60 / dt_s)):
        s = f.update(TravelEstimate(t, x, 0.0, sigma_m, True), v_cmd_mps)
        if s.slip >= 0.5:
            return t - t_step
        t += dt_s
    return math.inf
