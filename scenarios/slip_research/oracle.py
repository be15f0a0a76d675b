"""What the per-line travel allows: an oracle that knows the slip history's shape, the filter's ceiling.

The oracle is told the structure of the true slip history (its knots: where it steps, where a ramp starts
and ends, which pieces are constant; the oscillation as a chain of linear pieces) but not its values, and
fits them causally, at every line from the lines before it, by weighted least squares on the drive's own
recorded per-line travel (the matcher's errors as they were, heavy tails and all; Huber-reweighted). The
position is continuous, so the slip after a knot is learned from the travel since the knot alone, with the
position at the knot known from before. No filter that must also find the knots can do better on average,
so the oracle's pass rate on a recorded drive is an optimistic ceiling for that drive: where the oracle
misses a criterion, the per-line travel does not carry the information that the criterion needs.

The model: u = c - y (the commanded travel less the measured position) = a + sum_j theta_j G_j, with
G_j the commanded travel weighted by the piecewise-linear basis function of knot group j (knots whose
values the structure ties, e.g. both ends of a constant piece, share one group). At line i only the
groups that the data up to i can tell apart enter the fit; the estimate is the fitted slip at t_i and
its std from the fit's covariance, scaled by the weighted residual variance when that is above 1.
"""

from __future__ import annotations

import math

import numpy as np

from estimator.slip.alarms import AlarmConfig, StuckAlarm
from scenarios.judging.slip_events import Truth, event_metrics
from scenarios.judging.slip_oracle import KNOT_TOL, knots

MIN_LINES = 3
"""A knot group enters the fit once this many valid lines have weight on it."""
HUBER_K = 2.5
"""Huber reweighting of the residuals beyond this many sigma (two passes)."""
FLOOR_M = 0.001
"""Added in quadrature to every line's stated sigma."""
SCALE_RANGE = (0.05, 3.0)
"""The calibrated sigma's scale lies in this range."""
FLOOR_MAX_M = 0.02
"""... and its floor below this."""
CHI2_1_MEDIAN = 0.454936
"""Median of a chi-square variable with one degree of freedom."""
PRIOR = (0.5, 0.5)
"""Each slip value's prior (mean, std): the physical range [0, 1], weakly."""


def knot_groups(values: np.ndarray, tol: float = KNOT_TOL) -> np.ndarray:
    """Group id per knot: consecutive knots with the same value (a constant piece) share one parameter."""
    ids = np.zeros(len(values), dtype=int)
    for k in range(1, len(values)):
        ids[k] = ids[k - 1] + (abs(values[k] - values[k - 1]) > tol)
    return ids


def hat_basis(t_knots: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Piecewise-linear basis: column k is 1 at knot k, 0 at the others (held beyond the ends)."""
    eye = np.eye(len(t_knots))
    return np.stack([np.interp(t_s, t_knots, eye[k]) for k in range(len(t_knots))], axis=1)


def oracle_slip(drive: dict) -> tuple[np.ndarray, np.ndarray]:
    """The oracle's causal slip estimate and its std at every recorded line of a drive (NaN before it can)."""
    t = np.asarray(drive["t_s"], float)
    truth_t, truth_s = np.asarray(drive["truth_t_s"], float), np.asarray(drive["truth_slip"], float)
    idx = knots(truth_t, truth_s)
    tk, groups = truth_t[idx], knot_groups(truth_s[idx])
    ngroup = int(groups.max()) + 1
    tie = np.zeros((len(tk), ngroup))
    tie[np.arange(len(tk)), groups] = 1.0
    dc = np.asarray(drive["d_cmd_m"], float)
    b_line = hat_basis(tk, t) @ tie                      # slip basis value at each line (per group)
    b_mid = 0.5 * (b_line + np.vstack([b_line[:1], b_line[:-1]]))
    g = np.cumsum(b_mid * dc[:, None], axis=0)           # commanded travel weighted by each group's basis
    u = np.cumsum(dc) - np.asarray(drive["y_m"], float)
    valid = np.asarray(drive["valid"], bool) & np.isfinite(u)
    w0 = 1.0 / (np.asarray(drive["sigma_m"], float) ** 2 + FLOOR_M**2)
    seen = np.cumsum((b_mid * dc[:, None] > 0) & valid[:, None], axis=0)  # lines that tell each group
    est, sig = np.full(t.size, math.nan), np.full(t.size, math.nan)
    for i in range(t.size):
        use = valid[: i + 1]
        if use.sum() < 2 * MIN_LINES:
            continue
        cols = np.flatnonzero(seen[i] >= MIN_LINES)
        if cols.size == 0:
            continue
        x = np.column_stack([np.ones(int(use.sum())), g[: i + 1][use][:, cols]])
        est[i], sig[i] = _fit_at(x, u[: i + 1][use], w0[: i + 1][use], b_line[i, cols])
    return est, sig


def _fit_at(x: np.ndarray, u: np.ndarray, w: np.ndarray, basis_now: np.ndarray) -> tuple[float, float]:
    """Huber-reweighted weighted LS; the slip now (basis_now . theta) and its std."""
    ww = w.copy()
    prior_info = np.diag(np.r_[0.0, np.full(x.shape[1] - 1, PRIOR[1] ** -2)])
    prior_mean = np.r_[0.0, np.full(x.shape[1] - 1, PRIOR[0])]
    for _ in range(3):
        xtw = x.T * ww
        try:
            cov = np.linalg.inv(xtw @ x + prior_info)
        except np.linalg.LinAlgError:
            return math.nan, math.nan
        beta = cov @ (xtw @ u + prior_info @ prior_mean)
        z = (u - x @ beta) * np.sqrt(w)
        ww = w * np.minimum(1.0, HUBER_K / np.maximum(np.abs(z), 1e-12))
    dof = max(len(u) - x.shape[1], 1)
    scale = max(float(np.sum(ww * (u - x @ beta) ** 2)) / dof, 1.0)
    return float(basis_now @ beta[1:]), float(math.sqrt(scale * basis_now @ cov[1:, 1:] @ basis_now))


def calibration(err_m: np.ndarray, sigma_m: np.ndarray) -> tuple[float, float]:
    """(floor_m, scale) with which floor^2 + (scale sigma)^2 is the errors' variance, fitted on medians.

    The scale makes the median of err^2 / variance that of a chi-square with one degree of freedom on
    the lines of the upper half of sigma, the floor on the lower half; solved in turn. When the sigmas
    hardly differ (the upper half's median under twice the lower's) only the scale is fitted.
    """
    r2, s2 = np.asarray(err_m, float) ** 2, np.asarray(sigma_m, float) ** 2
    wide = s2 > np.median(s2)
    sharp = ~wide
    if not wide.any() or np.median(s2[wide]) < 4.0 * np.median(s2[sharp]):
        return 0.0, _solve(lambda a: float(np.median(r2 / (a * a * s2))), *SCALE_RANGE)
    floor, scale = 0.0, 1.0
    for _ in range(4):
        scale = _solve(lambda a, f2=floor**2: float(np.median(r2[wide] / (f2 + a * a * s2[wide]))),
                       *SCALE_RANGE)
        floor = _solve(lambda f, a2=scale**2: float(np.median(r2[sharp] / (f * f + a2 * s2[sharp]))),
                       0.0, FLOOR_MAX_M)
    return floor, scale


def _solve(median_of, lo: float, hi: float) -> float:
    """The x in [lo, hi] where the decreasing ``median_of(x)`` is the chi-square(1) median (clamped)."""
    if median_of(lo) <= CHI2_1_MEDIAN:
        return lo
    if median_of(hi) >= CHI2_1_MEDIAN:
        return hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if median_of(mid) > CHI2_1_MEDIAN else (lo, mid)
    return hi


def calibrated(drive: dict) -> dict:
    """The drive with each line's sigma replaced by floor^2 + (scale sigma)^2 fitted on its TRUE errors.

    The matcher's sigma ranks its lines but is mis-scaled: sharp fits are often off by more than they
    say, wide ones are usually better than they say. An oracle told the true errors' scale is the
    ceiling of a filter that calibrates the sigma online. The errors are taken about their 3 s running
    median (the map frame's slow offset is not a per-line error).
    """
    from scipy.ndimage import median_filter

    valid = np.asarray(drive["valid"], bool)
    err = (np.asarray(drive["y_m"], float) - np.asarray(drive["true_y_m"], float))[valid]
    err = err - median_filter(err, size=61, mode="nearest")
    sigma = np.asarray(drive["sigma_m"], float)
    floor, scale = calibration(err, sigma[valid])
    out = dict(drive)
    out["sigma_m"] = np.hypot(floor, scale * sigma)
    out["calibration"] = (floor, scale)
    return out


def oracle_metrics(drive: dict, alarm: AlarmConfig | None = None, settle_s: float = 3.0) -> dict:
    """The operator's criteria (event metrics) of the oracle's estimate (clamped to [0, 1]) and alarms."""
    est, sig = oracle_slip(drive)
    alarms = StuckAlarm(alarm)
    changes = []
    driving = np.asarray(drive["v_cmd_mps"], float) > 0
    out = np.where(driving, np.clip(est, 0.0, 1.0), math.nan)
    for i, ti in enumerate(drive["t_s"]):
        if math.isfinite(out[i]):
            changes += alarms.update(float(ti), float(out[i]), float(sig[i]))
    truth = Truth(drive["truth_t_s"], drive["truth_slip"], drive["truth_driving"])
    start = float(drive["move_start_s"]) + settle_s
    return event_metrics(np.asarray(drive["t_s"], float), out, changes, truth, alarms.config, start, sig)
