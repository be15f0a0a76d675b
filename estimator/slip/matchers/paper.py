"""The paper's matchers on feature points: M-1 (per-feature crossings) and M-2 (shift of the feature set).

Both follow Figure 12: for each feature F_j the reference lines are crossed with X = X_j (crossing
profile, a Y-Z polyline), and the feature's Z is compared with the profile at Y_j + shift over the
search range Delta'_y. The moving line is smoothed along the line exactly as the reference lines
are (RefMapConfig.smooth_points), so both sides carry the same smoothing bias.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimator.errors import NoEstimate
from estimator.slip.features import extract
from estimator.slip.matching import Location, MatchConfig, Matcher, MatchPrior, search_range
from estimator.slip.reference.refmap import LevelLine, ReferenceMap, smooth_line
from estimator.validation import BadValueError, check_integer, custom, number, text

CONTACT_TOL_M = 0.003
"""M-1: a feature "meets" its profile where the height gap is below this (catches tangent contacts)."""
TIE_M = 1e-6
"""M-2: mean height errors closer than this to the minimum tie."""
_ROW_M, _PAD_M = 1.0e4, 5.0e3
"""Profiles are searched as one array: row j lifted by j * _ROW_M, its NaN padding set to _PAD_M."""


def _even_count(value: Any) -> int:
    """An even number of features, at least 2."""
    n = check_integer(value, 2)
    if n % 2:
        raise BadValueError(f"{n!r} is not allowed; allowed: an even integer >= 2")
    return n


@dataclass(frozen=True)
class FeatureMatchConfig(MatchConfig):
    """The paper's feature matchers: the common settings, the feature extractor and the search step."""

    n_features: int = custom(10, _even_count, schema={"type": "integer", "minimum": 2, "multipleOf": 2},
                             doc="feature points of a line (even: half on each side)")
    features: str = text("F1", nonempty=True, doc="feature extractor by name")
    step_m: float = number(0.002, 0.0, None, lo_open=True, doc="step of the search over Y")


def _shifts(pts: np.ndarray, prior: MatchPrior, config: FeatureMatchConfig) -> np.ndarray:
    """Candidate positions Y inside Delta'_y at the configured step (both ends included)."""
    lo, hi = search_range(pts, prior, config)
    n = max(1, math.ceil((hi - lo) / config.step_m - 1e-9))
    ys: np.ndarray = lo + (hi - lo) * np.arange(n + 1) / n
    return ys


def _features(line: LevelLine, ys: np.ndarray, refmap: ReferenceMap, prior: MatchPrior,
              config: FeatureMatchConfig) -> np.ndarray:
    """Feature points of the smoothed line (LRF step order, no-echo steps kept as NaN) that the map covers.

    The whole line is smoothed as the reference lines are (same window, gaps kept), and a point
    counts only where the map has heights at both ends of the search range.
    """
    pts = smooth_line(np.asarray(line.points, dtype=float), refmap.config.smooth_points)
    with np.errstate(invalid="ignore"):
        ends = pts[None, :, 1] + np.array([ys[0], ys[-1]])[:, None]
        seen = np.asarray(refmap.covers(pts[None, :, 0] + prior.x_m, ends).all(axis=0))
    pts = np.where(seen[:, None], pts, np.nan)
    idx = extract(config.features, pts, config.n_features)
    if idx.size == 0:
        raise NoEstimate("no feature points")
    features: np.ndarray = pts[idx]
    return features


def profile_heights(f: np.ndarray, ys: np.ndarray, refmap: ReferenceMap, prior: MatchPrior) -> np.ndarray:
    """Reference height (F, S) of each feature's crossing profile at Y_j + ys; NaN outside or across gaps."""
    q = f[:, 1:2] + ys[None, :]
    py, pz = refmap.profiles(f[:, 0] + prior.x_m, (float(np.min(q)), float(np.max(q))))
    n_f, n_l = py.shape
    if n_l < 2:
        return np.full(q.shape, np.nan)
    n = np.isfinite(py).sum(axis=1)
    last = np.maximum(n - 1, 1)[:, None]
    # one sorted array of all profiles (row j lifted by j * _ROW_M): a single searchsorted for all features
    off = (np.arange(n_f) * _ROW_M)[:, None]
    flat = (np.where(np.isnan(py), _PAD_M, py) + off).ravel()
    base = (np.arange(n_f) * n_l)[:, None]
    local = np.searchsorted(flat, (q + off).ravel(), side="right").reshape(q.shape) - base
    i1 = base + np.minimum(np.maximum(local, 1), last)
    i0 = i1 - 1
    yf, zf = py.ravel(), pz.ravel()
    y0, y1 = yf[i0], yf[i1]
    gap = y1 - y0
    with np.errstate(invalid="ignore"):
        ok = (q >= py[:, :1]) & (q <= yf[base + last]) & (gap > 0) & (gap <= refmap.config.max_gap_y_m)
    ok &= (n >= 2)[:, None]
    w = (q - y0) / np.where(gap > 0, gap, 1.0)
    z0 = zf[i0]
    heights: np.ndarray = np.where(ok, z0 + w * (zf[i1] - z0), np.nan)
    return heights


def _z_prior(ys: np.ndarray, line: LevelLine, prior: MatchPrior) -> np.ndarray:
    """Height of the rover origin at candidate Y, climbing the previous Z along the pitch."""
    z: np.ndarray = prior.z_m + (ys - prior.y_m) * math.tan(line.pitch_rad)
    return z


class FeatureShiftMatcher(Matcher[FeatureMatchConfig]):
    """M-2 as the paper writes it: shift the whole feature set along Y; minimise the sum of absolute
    height errors (registered as "M2")."""

    name = "M2"
    config_type = FeatureMatchConfig
    fit_height_offset = False

    def _locate(self, pts: np.ndarray, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior) -> Location:
        ys = _shifts(pts, prior, self.config)
        f = _features(line, ys, refmap, prior, self.config)
        zp = _z_prior(ys, line, prior)
        h = profile_heights(f, ys, refmap, prior).T
        _require_relief(h)
        res = h - (f[None, :, 2] + zp[:, None])
        if self.fit_height_offset:
            res = _remove_attitude_lift(res, f, math.radians(self.config.attitude_error_deg))
        err = np.abs(res)
        fin = np.isfinite(err)  # no infinities here: the same as NaN, so the sum equals np.nansum
        n_ok = fin.sum(axis=1)
        mean_err = np.where(fin, err, 0.0).sum(axis=1) / np.maximum(n_ok, 1)
        cost = np.where(n_ok >= max(2, len(f) // 2), mean_err, np.inf)
        if not np.isfinite(cost).any():
            raise NoEstimate("feature points fall outside the reference map for every shift")
        k = _argmin_middle(cost)
        step = float(ys[1] - ys[0]) if len(ys) > 1 else self.config.step_m
        y = ys[k] + _parabola(cost, k) * step
        _, _, gy = refmap.height_grad(f[:, 0] + prior.x_m, f[:, 1] + y)
        res = err[k][np.isfinite(err[k])]
        info = np.nansum(gy**2)
        sigma = float(np.sqrt(np.mean(res**2) / info)) if info > 0 else math.inf
        return float(y), max(sigma, self.config.step_m / 2), float(_z_prior(np.array(y), line, prior))


class HeightOffsetShiftMatcher(FeatureShiftMatcher):
    """The project's M-2 variant "M2z": the paper's cost after a height-offset fit per shift.

    The heights are compared up to what the configured attitude error could do to the line: a pitch
    error lifts it by about Y * error, a roll error tilts it by X * error, which the paper's plain sum
    turns into a Y shift. Per shift, a least-squares a + b X (or a median offset) is removed when that
    bound exceeds CONTACT_TOL_M.
    """

    name = "M2z"
    fit_height_offset = True


def _remove_attitude_lift(res: np.ndarray, f: np.ndarray, err_rad: float) -> np.ndarray:
    """Residuals less what the attitude error bound could lift: a + b X (roll), a (pitch), or nothing."""
    if err_rad * float(np.max(np.abs(f[:, 0]))) > CONTACT_TOL_M and len(f) >= 4:
        return _remove_line(res, f[:, 0])
    if err_rad * float(np.median(np.abs(f[:, 1]))) > CONTACT_TOL_M:
        median = np.median if np.isfinite(res).all() else np.nanmedian
        lowered: np.ndarray = res - median(res, axis=1, keepdims=True)
        return lowered
    return res


def _remove_line(res: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Residuals (S, F) less, per shift, a least-squares line a + b X (attitude errors tilt the line)."""
    w = np.isfinite(res)
    r = np.where(w, res, 0.0)
    n, sx, sxx = w.sum(1), (w * x).sum(1), (w * x * x).sum(1)
    sr, sxr = r.sum(1), (r * x).sum(1)
    det = n * sxx - sx * sx
    ok = (n >= 3) & (det > 1e-9 * np.maximum(n * sxx, 1e-12))
    b = np.where(ok, (n * sxr - sx * sr) / np.where(ok, det, 1.0), 0.0)
    a = (sr - b * sx) / np.maximum(n, 1)
    straightened: np.ndarray = res - a[:, None] - b[:, None] * x[None, :]
    return straightened


def _require_relief(h: np.ndarray, tol_m: float = CONTACT_TOL_M) -> None:
    """Raise NoEstimate when no feature's profile changes by tol_m over Delta'_y (nothing to match)."""
    fin = np.isfinite(h)
    relief = np.where(fin, h, -np.inf).max(axis=0) - np.where(fin, h, np.inf).min(axis=0)
    if not (relief >= tol_m).any():
        raise NoEstimate(f"flat profiles: no feature's reference height changes by {tol_m * 1e3:.0f} mm")


def _argmin_middle(cost: np.ndarray) -> int:
    """Index of the minimum; on a tie (flat cost) the middle of the tied run nearest the first minimum."""
    best = float(np.min(cost))
    tied = np.flatnonzero(cost <= best + TIE_M)
    run = tied[: 1 + int(np.argmax(np.diff(np.append(tied, tied[-1] + 2)) > 1))]
    return int(run[len(run) // 2])


def _parabola(cost: np.ndarray, k: int) -> float:
    """Sub-step offset of the minimum from a parabola through three neighbours."""
    if k == 0 or k == len(cost) - 1 or not np.isfinite(cost[k - 1 : k + 2]).all():
        return 0.0
    a, b, c = cost[k - 1], cost[k], cost[k + 1]
    den = a - 2 * b + c
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5)) if den > 0 else 0.0


def contact_candidates(g: np.ndarray, ys: np.ndarray, tol_m: float = CONTACT_TOL_M,
                       wide: bool = False) -> np.ndarray:
    """Where a height gap g(ys) meets zero, by runs of |g| < tol_m: every crossing, or the closest approach.

    Each sign change in a run gives the interpolated crossing; a run without one (the feature just
    misses a profile peak or trough: a tangent) gives the position of the smallest |g|.
    """
    near = np.isfinite(g) & (np.abs(np.nan_to_num(g, nan=np.inf)) < tol_m)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], near.astype(np.int8), [0]])))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        seg = g[a:b]
        s = np.flatnonzero(np.sign(seg[:-1]) * np.sign(seg[1:]) < 0)
        if not _informative(seg, s.size, a == 0 or b == len(g), len(g), tol_m, wide):
            continue
        if s.size == 0:
            out.append(ys[a + int(np.argmin(np.abs(seg)))])
        for i in a + s:
            out.append(ys[i] + (ys[i + 1] - ys[i]) * g[i] / (g[i] - g[i + 1]))
    return np.array(out)


def _informative(seg: np.ndarray, n_cross: int, at_end: bool, n: int, tol_m: float, wide: bool) -> bool:
    """A run locates the feature unless it spans half the range (a flat profile) or is a miss at an end.

    With ``wide`` a long run still counts when it crosses zero and its gap changes by tol_m.
    """
    if n_cross == 0 and at_end:
        return False
    if len(seg) <= n // 2:
        return True
    return wide and n_cross >= 1 and float(np.ptp(seg)) >= tol_m


class FeatureCrossingMatcher(Matcher[FeatureMatchConfig]):
    """M-1: per feature, where its Z meets the crossing profile in Delta'_y; consistent candidates, mean."""

    name = "M1"
    config_type = FeatureMatchConfig

    def _locate(self, pts: np.ndarray, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior) -> Location:
        ys = _shifts(pts, prior, self.config)
        f = _features(line, ys, refmap, prior, self.config)
        zp = _z_prior(ys, line, prior)
        gaps = profile_heights(f, ys, refmap, prior) - (f[:, 2:3] + zp[None, :])
        cands = [c for c in (contact_candidates(g, ys) for g in gaps) if c.size]
        if not cands:  # only gentle slopes: accept the wide single crossings
            cands = [c for c in (contact_candidates(g, ys, wide=True) for g in gaps) if c.size]
        if not cands:
            raise NoEstimate("no feature meets the crossing profile inside the search range")
        chosen = _consistent(cands)
        y = float(np.mean(chosen))
        sigma = float(np.std(chosen) / math.sqrt(len(chosen))) if len(chosen) > 1 else math.inf
        sigma = max(sigma, self.config.step_m / 2)
        if not math.isfinite(sigma):
            sigma = float(ys[-1] - ys[0]) / math.sqrt(12)
        return y, sigma, float(_z_prior(np.array(y), line, prior))


def _consistent(cands: list[np.ndarray]) -> np.ndarray:
    """Pick per feature the candidate closest to the others (start from the unique ones), three passes."""
    unique = [c[0] for c in cands if c.size == 1]
    ref = float(np.median(unique if unique else np.concatenate(cands)))
    for _ in range(3):
        chosen = np.array([c[np.argmin(np.abs(c - ref))] for c in cands])
        ref = float(np.mean(chosen))
    return chosen
