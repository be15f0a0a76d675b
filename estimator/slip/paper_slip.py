"""The paper's slip ratio from travel estimates: equation 4 over n lines, and its quadratic spline."""

from __future__ import annotations

from typing import Final

import numpy as np
from scipy.interpolate import LSQUnivariateSpline

from estimator.errors import ConfigError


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


SPLINE_DEGREE: Final = 2
"""The paper's spline is quadratic."""


def _knots(t_s: np.ndarray, knot_s: float) -> np.ndarray:
    """Interior knots ``knot_s`` apart, leaving out each whose span from the previous kept knot, or to the
    end, would hold fewer than degree + 1 samples (a gap in the travel estimates): FITPACK refuses knots
    with no data between them (the Schoenberg-Whitney condition). Without gaps every knot stays."""
    need, kept, prev = SPLINE_DEGREE + 1, [], t_s[0]
    for knot in np.arange(t_s[0] + knot_s, t_s[-1] - 0.5 * knot_s, knot_s):
        if np.count_nonzero((t_s > prev) & (t_s < knot)) >= need and np.count_nonzero(t_s > knot) >= need:
            kept.append(knot)
            prev = knot
    return np.array(kept)


def spline_slip(t_s: np.ndarray, travel_m: np.ndarray, v_cmd_mps: float | np.ndarray,
                knot_s: float = 2.0) -> np.ndarray:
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
    spl = LSQUnivariateSpline(tk, xk, _knots(tk, knot_s), k=SPLINE_DEGREE)
    v_cmd = np.broadcast_to(np.asarray(v_cmd_mps, dtype=float), t.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        slip: np.ndarray = np.where(v_cmd > 0, 1.0 - spl.derivative()(t) / v_cmd, np.nan)
    return slip
