"""The paper's matchers on feature points: M-1 (per-feature crossings) and M-2 (shift of the feature set)."""

from __future__ import annotations

import math

import numpy as np

from estimator.errors import NoEstimate
from estimator.features import extract
from estimator.matching import Matcher, MatchPrior, search_range
from estimator.refmap import LevelLine, ReferenceMap


def _shifts(pts: np.ndarray, prior: MatchPrior, config) -> np.ndarray:
    """Candidate positions Y inside Delta'_y at the configured step."""
    lo, hi = search_range(pts, prior, config)
    return np.arange(lo, hi + 0.5 * config.step_m, config.step_m)


def _features(pts: np.ndarray, ys: np.ndarray, refmap: ReferenceMap, prior: MatchPrior, config) -> np.ndarray:
    """Feature points, by the configured extractor, among the points the map covers over the whole range."""
    x = pts[:, 0] + prior.x_m
    seen = refmap.covers(x, pts[:, 1] + ys[0]) & refmap.covers(x, pts[:, 1] + ys[-1])
    pts = pts[seen]
    idx = extract(config.features, pts, config.n_features)
    if idx.size == 0:
        raise NoEstimate("no feature points")
    return pts[idx]


def _z_prior(ys: np.ndarray, line: LevelLine, prior: MatchPrior) -> np.ndarray:
    """Height of the rover origin at candidate Y, climbing the previous Z along the pitch."""
    return prior.z_m + (ys - prior.y_m) * math.tan(line.pitch_rad)


class FeatureShiftMatcher(Matcher):
    """M-2: shift the whole feature set along Y; minimise the sum of absolute height errors."""

    name = "M2"

    def _locate(self, pts: np.ndarray, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior):
        ys = _shifts(pts, prior, self.config)
        f = _features(pts, ys, refmap, prior, self.config)
        zp = _z_prior(ys, line, prior)
        h = refmap.height(f[None, :, 0] + prior.x_m, f[None, :, 1] + ys[:, None])
        err = np.abs(f[None, :, 2] + zp[:, None] - h)
        n_ok = np.isfinite(err).sum(axis=1)
        with np.errstate(invalid="ignore"):
            mean_err = np.nansum(err, axis=1) / np.maximum(n_ok, 1)
        cost = np.where(n_ok >= max(2, len(f) // 2), mean_err, np.inf)
        if not np.isfinite(cost).any():
            raise NoEstimate("feature points fall outside the reference map for every shift")
        k = int(np.argmin(cost))
        y = ys[k] + _parabola(cost, k) * self.config.step_m
        _, _, gy = refmap.height_grad(f[:, 0] + prior.x_m, f[:, 1] + y)
        res = err[k][np.isfinite(err[k])]
        info = np.nansum(gy**2)
        sigma = float(np.sqrt(np.mean(res**2) / info)) if info > 0 else math.inf
        return float(y), max(sigma, self.config.step_m / 2), float(_z_prior(np.array(y), line, prior))


def _parabola(cost: np.ndarray, k: int) -> float:
    """Sub-step offset of the minimum from a parabola through three neighbours."""
    if k == 0 or k == len(cost) - 1 or not np.isfinite(cost[k - 1 : k + 2]).all():
        return 0.0
    a, b, c = cost[k - 1], cost[k], cost[k + 1]
    den = a - 2 * b + c
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5)) if den > 0 else 0.0


class FeatureCrossingMatcher(Matcher):
    """M-1: per feature, where its Z meets the crossing profile in Delta'_y; consistent candidates, mean."""

    name = "M1"

    def _locate(self, pts: np.ndarray, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior):
        ys = _shifts(pts, prior, self.config)
        f = _features(pts, ys, refmap, prior, self.config)
        zp = _z_prior(ys, line, prior)
        py, pz = refmap.profiles(f[:, 0] + prior.x_m)
        cands = []
        for j in range(len(f)):
            n = int(np.isfinite(py[j]).sum())
            if n < 2:
                continue
            prof = np.interp(f[j, 1] + ys, py[j, :n], pz[j, :n], left=np.nan, right=np.nan)
            g = prof - (f[j, 2] + zp)
            s = np.flatnonzero(np.isfinite(g[:-1]) & np.isfinite(g[1:]) & (np.sign(g[:-1]) != np.sign(g[1:])))
            if s.size:
                cands.append(ys[s] + (ys[s + 1] - ys[s]) * g[s] / (g[s] - g[s + 1]))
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
