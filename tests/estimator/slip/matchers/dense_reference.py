"""The dense matcher as it was written before the fast path: the oracle the fast path is tested against.

Each start refined on its own, the map read through ReferenceMap.height / height_grad_raw (four
corner gathers, NaN where not covered), off-map points cut out. Test code only.
"""

from __future__ import annotations

import math

import numpy as np

from estimator.slip.matchers.dense import DenseMatcher
from estimator.slip.matchers.dense_fit import rotation

_N_PARAMS = 5


class ReferenceDense(DenseMatcher):
    """DenseMatcher with the straightforward per-start fit and map reads (the fast path's oracle)."""

    def _fit_starts(self, pts, refmap, prior, starts, z_prior):
        return [self._refine(pts, refmap, prior, st, z_prior) for st in starts]

    def _coarse_cost(self, sub, ys, yaw, refmap, prior):
        """Per shift for one yaw correction: truncated-L1 cost over the covered points, fitted offset, and
        the cost that picks the starts (each point off the map at the truncation)."""
        cfg = self.config
        sx = sub[:, 0] - yaw * sub[:, 1]
        sy = sub[:, 1] + yaw * sub[:, 0]
        h = refmap.height(sx[None, :] + prior.x_m, sy[None, :] + ys[:, None])
        r = sub[None, :, 2] - h
        w = np.isfinite(r)
        r0 = np.where(w, r, 0.0)
        x = np.broadcast_to(sx[None, :], r.shape) * w
        s0, s1, s2 = w.sum(1), x.sum(1), (x * x).sum(1)
        t0, t1 = r0.sum(1), (x * r0).sum(1)
        det = s0 * s2 - s1 * s1
        ok = (s0 >= 0.5 * len(sub)) & (det > 1e-9)
        det = np.where(ok, det, 1.0)
        a = (s2 * t0 - s1 * t1) / det
        b = (s0 * t1 - s1 * t0) / det
        e = np.minimum(np.abs(r0 - a[:, None] - b[:, None] * sx[None, :]), cfg.truncate_m)
        covered = np.where(ok, (e * w).sum(1) / np.maximum(s0, 1), np.inf)
        # for choosing the starts a point off the map costs the truncation: no shift wins by losing points
        # (the relief test keeps the mean over the covered points)
        lost = (len(sub) - s0) * cfg.truncate_m / len(sub)
        pick = np.where(ok, s0 / len(sub) * np.where(ok, covered, 0.0) + lost, np.inf)
        return covered, a, pick

    def _refine(self, pts, refmap, prior, start, z_prior):
        """Robust Gauss-Newton; (cost, theta, formal sigma_y, reported sigma_y, covariance) or None."""
        cfg = self.config
        s_att = math.radians(max(cfg.attitude_error_deg, 0.05))
        theta = np.array([start[0], start[1], 0.0, 0.0, start[2]])
        centre = np.array([0.0, z_prior, 0.0, 0.0, 0.0])
        inv_var = np.array([0.0, 1.0 / cfg.z_prior_sigma_m**2, *([1.0 / s_att**2] * 3)])
        damping = np.diag(inv_var + 1e-3)
        c = cfg.robust_scale_m
        jac_t = np.empty((_N_PARAMS, len(pts)))
        for _ in range(cfg.iterations):
            q0 = pts @ rotation(theta[2], theta[3], theta[4]).T
            h, hx, hy, inside = refmap.height_grad_raw(q0[:, 0] + prior.x_m, q0[:, 1] + theta[0])
            m = inside & np.isfinite(h)  # the gradient is finite wherever the height is (same grid nodes)
            n = int(np.count_nonzero(m))
            if n < cfg.min_points:
                return None
            r = q0[:, 2] + theta[1] - h
            px, py, pz = q0.T
            if n < len(pts):
                r, hx, hy, px, py, pz = r[m], hx[m], hy[m], px[m], py[m], pz[m]
            j = jac_t[:, :n]
            np.negative(hy, out=j[0])
            j[1] = 1.0
            j[2] = py + hy * pz
            j[3] = -px - hx * pz
            j[4] = hx * py - hy * px
            u = r / c
            wgt = 1.0 / (1.0 + u * u)
            w_sum = float(wgt.sum())
            s2 = max(float(wgt @ (r * r)) / max(w_sum - _N_PARAMS, 1), 1e-8)
            scale = min(1.0, cfg.effective_points / w_sum) / s2
            jw = j * (scale * wgt)
            a = jw @ j.T + damping
            step = -np.linalg.solve(a, jw @ r + inv_var * (theta - centre))
            theta = theta + step
            if abs(step[0]) < 1e-5 and abs(step[1]) < 1e-5:
                break
        cov = np.linalg.inv(a)
        sigma_formal = math.sqrt(max(cov[0, 0], 0.0))
        sigma = math.hypot(cfg.sigma_inflation * sigma_formal, cfg.sigma_floor_m,
                           _map_sigma_m(hy, wgt, cfg.map_height_error_m))
        q0 = pts @ rotation(theta[2], theta[3], theta[4]).T
        h, _, _, inside = refmap.height_grad_raw(q0[:, 0] + prior.x_m, q0[:, 1] + theta[0])
        m = inside & np.isfinite(h)
        if int(np.count_nonzero(m)) < cfg.min_points:
            return None
        r = (q0[:, 2] + theta[1] - h)[m]
        u = r / c
        wgt = 1.0 / (1.0 + u * u)
        s2 = max(float(wgt @ (r * r)) / max(float(wgt.sum()) - _N_PARAMS, 1), 1e-8)
        point_cost = np.full(len(pts), np.nan)
        point_cost[m] = np.log1p(u * u)
        data = float(point_cost[m].mean()) * c * c * cfg.effective_points
        cost = (data, float((inv_var * (theta - centre) ** 2).sum()), s2)
        return cost, theta, sigma_formal, sigma, cov, point_cost


def _map_sigma_m(hy: np.ndarray, wgt: np.ndarray, height_error_m: float) -> float:
    """Y error a shared map height error causes: height error / weighted RMS slope along Y."""
    if height_error_m <= 0:
        return 0.0
    slope = math.sqrt(float((wgt * hy * hy).sum() / max(float(wgt.sum()), 1e-12)))
    return height_error_m / max(slope, 1e-3)
