"""The project's matcher: all points, coarse search in Y, robust Gauss-Newton on y, z, attitude, priors."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from estimator.errors import NoEstimate
from estimator.slip.matchers.dense_fit import FineFit, Start, fit_starts
from estimator.slip.matching import (
    Location,
    MatchConfig,
    Matcher,
    MatchPrior,
    check_coverage,
    search_range,
    valid_points,
)
from estimator.slip.reference.refmap import LevelLine, ReferenceMap, smooth_line
from estimator.slip.travel_estimate import AttitudeFit
from estimator.validation import flag, integer, number


@dataclass(frozen=True)
class DenseConfig(MatchConfig):
    """Settings of the dense matcher: the common MatchConfig settings plus its own."""

    coarse_margin_m: float = number(0.2, 0.0, None)
    """The coarse search looks this much further on both sides (a prior this far off is still found)."""
    coarse_step_m: float = number(0.01, 0.0, None, lo_open=True)
    coarse_points: int = integer(160, 1)
    truncate_m: float = number(0.05, 0.0, None, lo_open=True)
    starts: int = integer(2, 1)
    coarse_yaws: int = integer(1, 1)
    iterations: int = integer(5, 1)
    """Gauss-Newton iterations at most per start (the winning start has mostly converged by 4 or 5; a start
    that is still moving then is a wrong minimum, which more iterations only polish: 8 cost 19 % more time
    on the bench's Figure 15 lines for a 0.04 mm larger RMSE)."""
    robust_scale_m: float = number(0.01, 0.0, None, lo_open=True)
    z_prior_sigma_m: float = number(0.002, 0.0, None, lo_open=True)
    effective_points: float = number(50.0, 0.0, None, lo_open=True)
    sigma_floor_m: float = number(0.001, 0.0, None)
    sigma_inflation: float = number(1.5, 0.0, None)
    map_height_error_m: float = number(0.0005, 0.0, None)
    """Reference-map height error shared by a line's points: sigma_y gains it / the RMS slope along Y."""
    degenerate_sigma_m: float = number(0.01, 0.0, None, lo_open=True)
    noise_weights: bool = flag(False)
    """Weight each point by its range noise projected on the residual (ray direction, map slope, range)."""
    range_noise_m: float = number(0.003, 0.0, None, lo_open=True)
    """The LRF's range noise (1 sigma) that ``noise_weights`` assumes at zero range."""
    range_noise_per_m: float = number(0.0, 0.0, None)
    """Its growth per metre of range (0: the same at every range, the ideal sensor)."""
    smooth_points: int = integer(9, 0)
    min_contrast: float = number(0.4, 0.0, None)


class DenseMatcher(Matcher[DenseConfig]):
    """All valid points; coarse search over Y; robust Gauss-Newton on y, z, pitch, roll, yaw with priors."""

    name = "dense"
    config_type = DenseConfig

    def _locate(self, pts: np.ndarray, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior) -> Location:
        pts = smooth_line(pts, self.config.smooth_points)
        z_prior = prior.z_m + 0.5 * prior.d_cmd_m * math.tan(line.pitch_rad)
        starts = self._coarse(pts, refmap, prior)
        sols = [s for s in self._fit_starts(pts, refmap, prior, starts, z_prior) if s is not None]
        if not sols:
            raise NoEstimate("refinement left too few points on the reference map")
        _, theta, sigma_formal, sigma, cov, _ = _best(sols, self.config)
        if sigma_formal > self.config.degenerate_sigma_m:
            raise NoEstimate(
                f"degenerate terrain: too little relief along Y (sigma_y {sigma_formal * 1e3:.1f} mm)"
            )
        return float(theta[0]), float(sigma), float(theta[1]), _attitude_fit(theta, cov)

    def fit_attitude(self, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior) -> AttitudeFit | None:
        """The attitude correction of a line the travel match flags (flat ground, attitude moving in the
        rotation): the fine fit from the coarse start, or from the prior's Y where Y is degenerate."""
        try:
            pts = valid_points(dataclasses.replace(line, attitude_steady=True), self.config)
            check_coverage(pts, refmap, prior, self.config)
        except NoEstimate:
            return None
        pts = smooth_line(pts, self.config.smooth_points)
        z_prior = prior.z_m + 0.5 * prior.d_cmd_m * math.tan(line.pitch_rad)
        try:
            start = self._coarse(pts, refmap, prior)[0]
        except (NoEstimate, IndexError):
            start = (prior.y_m + prior.d_cmd_m, z_prior, 0.0)
        sol = self._fit_starts(pts, refmap, prior, [start], z_prior)[0]
        return None if sol is None else _attitude_fit(sol[1], sol[4])

    def _fit_starts(self, pts: np.ndarray, refmap: ReferenceMap, prior: MatchPrior, starts: list[Start],
                    z_prior: float) -> list[FineFit | None]:
        """The fine fit from each start (None where it failed), all starts iterated together."""
        return fit_starts(pts, refmap.cells, prior.x_m, starts, z_prior, self.config)

    def _coarse(self, pts: np.ndarray, refmap: ReferenceMap, prior: MatchPrior) -> list[Start]:
        """Starting (y, z, yaw) from a truncated-L1 cost over Y and a few yaws, offset and roll removed."""
        cfg = self.config
        lo, hi = search_range(pts, prior, cfg, cfg.coarse_margin_m)
        ys = np.arange(lo, hi + 0.5 * cfg.coarse_step_m, cfg.coarse_step_m)
        sub = pts[:: max(1, len(pts) // cfg.coarse_points)]
        if cfg.coarse_yaws == 1:
            yaws = np.zeros(1)
            cost, offset, pick = self._coarse_cost(sub, ys, 0.0, refmap, prior)
            k_yaw = np.zeros(ys.size, dtype=np.intp)
        else:
            yaws = math.radians(cfg.attitude_error_deg) * np.linspace(-1.0, 1.0, cfg.coarse_yaws)
            per_yaw = [self._coarse_cost(sub, ys, g, refmap, prior) for g in yaws]
            costs, offsets, picks = (np.array(v) for v in zip(*per_yaw, strict=True))
            k_yaw = np.argmin(np.where(np.isfinite(costs), costs, np.inf), axis=0)
            cols = np.arange(ys.size)
            cost, offset, pick = costs[k_yaw, cols], offsets[k_yaw, cols], picks[k_yaw, cols]
        fin = cost[np.isfinite(cost)]
        if not fin.size:
            raise NoEstimate("line falls outside the reference map over the whole search range")
        self.last_contrast = float((np.median(fin) - fin.min()) / max(fin.min(), 1e-6))
        if self.last_contrast < cfg.min_contrast:
            raise NoEstimate(
                f"degenerate terrain: too little relief along Y (cost contrast {self.last_contrast:.2f})"
            )
        return [(ys[k], -offset[k], yaws[k_yaw[k]]) for k in _minima(pick, cfg.starts)]

    def _coarse_cost(self, sub: np.ndarray, ys: np.ndarray, yaw: float, refmap: ReferenceMap,
                     prior: MatchPrior) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per shift for one yaw correction: truncated-L1 cost over the covered points, fitted offset, and
        the cost that picks the starts (each point off the map at the truncation)."""
        cfg = self.config
        cells = refmap.cells
        sx = sub[:, 0] - yaw * sub[:, 1]
        sy = sub[:, 1] + yaw * sub[:, 0]
        ox, oy = cells.offsets(prior.x_m, 0.0)
        inv_c = 1.0 / cells.cell_m
        k, tx, ty = cells.fractions(sx * inv_c + ox, (sy * inv_c + oy)[None, :] + (ys * inv_c)[:, None])
        h, on = cells.height(k, tx, ty)
        w = on.astype(float)
        r0 = (sub[None, :, 2] - h) * w  # 0 off the map (h is 0 there, never NaN)
        s0, s1, s2 = (w @ np.stack([np.ones_like(sx), sx, sx * sx], axis=1)).T
        t0, t1 = (r0 @ np.stack([np.ones_like(sx), sx], axis=1)).T
        det = s0 * s2 - s1 * s1
        ok = (s0 >= 0.5 * len(sub)) & (det > 1e-9)
        det = np.where(ok, det, 1.0)
        a = (s2 * t0 - s1 * t1) / det
        b = (s0 * t1 - s1 * t0) / det
        e = np.multiply(b[:, None], sx[None, :])  # |r0 - a - b x| truncated, in place
        np.subtract(r0, e, out=e)
        e -= a[:, None]
        np.abs(e, out=e)
        np.minimum(e, cfg.truncate_m, out=e)
        covered = np.where(ok, np.einsum("ij,ij->i", e, w) / np.maximum(s0, 1), np.inf)
        # for choosing the starts a point off the map costs the truncation: no shift wins by losing points
        # (the relief test keeps the mean over the covered points)
        lost = (len(sub) - s0) * cfg.truncate_m / len(sub)
        pick = np.where(ok, s0 / len(sub) * np.where(ok, covered, 0.0) + lost, np.inf)
        return covered, a, pick


def _best(sols: list[FineFit], cfg: DenseConfig) -> FineFit:
    """The solution of least robust cost, compared on the points the map covers at every solution.

    A mean over each solution's own covered points would let a wrong shift win by moving the line's
    hard points off the map (into an occlusion gap); on the common points it cannot.
    """
    if len(sols) == 1:
        return sols[0]
    common = np.logical_and.reduce([np.isfinite(s[5]) for s in sols])
    s2 = min(s[0][2] for s in sols)
    scale = cfg.robust_scale_m ** 2 * cfg.effective_points / s2
    if common.sum() < cfg.min_points:
        return min(sols, key=lambda s: s[0][0] / s2 + s[0][1])
    return min(sols, key=lambda s: float(s[5][common].mean()) * scale + s[0][1])


def _attitude_fit(theta: np.ndarray, cov: np.ndarray) -> AttitudeFit:
    """The pitch, roll and yaw corrections of a fine-fit solution with their posterior stds."""
    pitch, roll, yaw = (float(v) for v in theta[2:])
    sd_pitch, sd_roll, sd_yaw = (float(v) for v in np.sqrt(np.maximum(np.diag(cov)[2:], 0.0)))
    return AttitudeFit(pitch, roll, yaw, sd_pitch, sd_roll, sd_yaw, float(theta[1]))


def _minima(cost: np.ndarray, k: int) -> list[int]:
    """Indices of up to k lowest local minima of a 1-D cost."""
    c = np.where(np.isfinite(cost), cost, np.inf)
    low = np.isfinite(c)
    low[1:] &= c[1:] <= c[:-1]  # not above the left neighbour (none at the ends)
    low[:-1] &= c[:-1] <= c[1:]
    idx = np.flatnonzero(low)
    return [int(i) for i in idx[np.argsort(c[idx])][:k]]
