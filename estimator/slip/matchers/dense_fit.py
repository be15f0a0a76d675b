"""The dense matcher's fine fit: robust Gauss-Newton on y, z, pitch, roll and yaw from every start at once.

The starts of one line share the points and the map, so they are iterated together on (starts,
points) arrays: numpy's per-call cost, which dominates on a few hundred points, is paid once per
iteration, not once per start. Each start keeps its own stopping rule (a start that has converged
is frozen while the others go on) and its own failure (too few points on the map), so every start
ends exactly where it would alone. Points off the map get weight 0 instead of being cut out.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from estimator.constants import LRF_MOUNT_HEIGHT_M
from estimator.slip.reference.grid_cells import CellLookup, GridCells

if TYPE_CHECKING:
    from estimator.slip.matchers.dense import DenseConfig

N_PARAMS = 5
"""Unknowns of the fine fit: y, z, pitch, roll and yaw corrections."""
_STEP_TOL_M = 1e-5
"""Iteration stops once the y and z steps are both below this."""

Start = tuple[float, float, float]
"""Where a fine fit starts: (y_m, z_m, yaw_rad)."""
PointCosts = tuple[float, float, np.ndarray]
"""A solution's data cost, residual variance s2 and per-point cost (NaN off the map)."""
_MIN_PROJECTION = 0.05
"""Floor of a ray's projection on the residual (|u_z - grad h . u|): a grazing ray keeps a finite sigma."""


class Rays(NamedTuple):
    """Each point's ray from the LRF (unit vectors (3, N)) and the range noise variance along it (N,)."""

    u: np.ndarray
    var_m2: np.ndarray


def point_rays(pts_t: np.ndarray, cfg: DenseConfig) -> Rays | None:
    """The rays of the line's points (3, N) from the LRF above the rover and their range noise variance
    (``range_noise_m``, growing by ``range_noise_per_m`` per m); None without ``noise_weights``."""
    if not cfg.noise_weights:
        return None
    d = pts_t - np.array([[0.0], [0.0], [LRF_MOUNT_HEIGHT_M]])
    rng = np.sqrt(np.einsum("in,in->n", d, d))
    return Rays(d / rng, cfg.range_noise_m**2 + (cfg.range_noise_per_m * rng) ** 2)


def _point_weights(rays: Rays | None, hx: np.ndarray, hy: np.ndarray, on: np.ndarray) -> np.ndarray:
    """Per solution and point: the inverse of the range noise projected on the residual, sigma_r^2
    (u_z - grad h . u)^2, over its mean on the map (1 on average: the sums keep their scale); ``on``
    (0 off the map) without rays."""
    if rays is None:
        return on.astype(float)
    u = rays.u
    proj = u[2] - hx * u[0] - hy * u[1]
    np.abs(proj, out=proj)
    np.maximum(proj, _MIN_PROJECTION, out=proj)
    proj *= proj
    proj *= rays.var_m2
    inv: np.ndarray = on / proj
    inv *= (on.sum(axis=1) / np.maximum(inv.sum(axis=1), 1e-300))[:, None]
    return inv


class FineFit(NamedTuple):
    """One start's fine-fit solution."""

    costs: tuple[float, float, float]
    """(data cost, prior cost, residual variance s2)."""
    theta: np.ndarray
    """y, z, pitch, roll and yaw corrections."""
    sigma_formal_m: float
    sigma_m: float
    """The reported sigma_y: the formal one inflated, floored and with the map's height error."""
    cov: np.ndarray
    point_cost: np.ndarray


def rotation(a: float, b: float, g: float) -> np.ndarray:
    """Correction Rz(g) Ry(b) Rx(a): yaw, roll, pitch corrections of the line."""
    ca, sa, cb, sb, cg, sg = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(g), math.sin(g)
    return np.array([
        [cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa],
        [sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa],
        [-sb, cb * sa, cb * ca],
    ])


def _turned(pts_t: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The line's points (3, N) turned by each solution's attitude correction: (S, 3, N)."""
    turned: np.ndarray = np.stack([rotation(t[2], t[3], t[4]) for t in theta]) @ pts_t
    return turned


def _lookup(cells: GridCells, q: np.ndarray, theta: np.ndarray, offsets: tuple[float, float]) -> CellLookup:
    """Cell index and fractions of the turned points shifted by each solution's y."""
    inv_c = 1.0 / cells.cell_m
    return cells.fractions(q[:, 0] * inv_c + offsets[0], (q[:, 1] + theta[:, :1]) * inv_c + offsets[1])


def fit_starts(pts: np.ndarray, cells: GridCells, x_m: float, starts: list[Start], z_prior: float,
               cfg: DenseConfig) -> list[FineFit | None]:
    """Fine fit from each (y, z, yaw) start; per start (cost, theta, formal sigma_y, reported sigma_y,
    covariance, per-point cost) or None where too few points stay on the map."""
    pts_t = np.ascontiguousarray(pts.T)
    rays = point_rays(pts_t, cfg)
    n_starts = len(starts)
    s_att = math.radians(max(cfg.attitude_error_deg, 0.05))
    theta = np.array([[st[0], st[1], 0.0, 0.0, st[2]] for st in starts], dtype=float)
    centre = np.array([0.0, z_prior, 0.0, 0.0, 0.0])
    inv_var = np.array([0.0, 1.0 / cfg.z_prior_sigma_m**2, *([1.0 / s_att**2] * 3)])
    damping = np.diag(inv_var + 1e-3)
    offsets = cells.offsets(x_m, 0.0)
    alive = np.ones(n_starts, dtype=bool)
    normal = np.zeros((n_starts, N_PARAMS, N_PARAMS))
    map_sigma = np.zeros(n_starts)
    idx = np.arange(n_starts)  # the starts still moving
    for _ in range(cfg.iterations):
        th = theta[idx]
        a, g, msig, enough = _normal_equations(pts_t, cells, th, offsets, cfg, rays)
        if not enough.all():
            alive[idx[~enough]] = False
            idx, th, a, g, msig = idx[enough], th[enough], a[enough], g[enough], msig[enough]
        g += inv_var * (th - centre)
        a += damping
        step = np.linalg.solve(a, g[..., None])[..., 0]
        theta[idx] = th - step
        normal[idx], map_sigma[idx] = a, msig
        idx = idx[np.abs(step[:, :2]).max(axis=1) >= _STEP_TOL_M]  # stops once the y and z steps are small
        if idx.size == 0:
            break
    out: list[FineFit | None] = [None] * n_starts
    idx = np.flatnonzero(alive)
    if idx.size:
        costs = _final_costs(pts_t, cells, theta[idx], offsets, cfg, rays)
        covs = np.linalg.inv(normal[idx])
        for i, cov, ms, fc in zip(idx, covs, map_sigma[idx], costs, strict=True):
            if fc is None:
                continue
            sigma_formal = math.sqrt(max(cov[0, 0], 0.0))
            sigma = math.hypot(cfg.sigma_inflation * sigma_formal, cfg.sigma_floor_m, ms)
            data, s2, point_cost = fc
            prior_cost = float((inv_var * (theta[i] - centre) ** 2).sum())
            out[i] = FineFit((data, prior_cost, s2), theta[i].copy(), sigma_formal, sigma, cov, point_cost)
    return out


def _normal_equations(pts_t: np.ndarray, cells: GridCells, theta: np.ndarray, offsets: tuple[float, float],
                      cfg: DenseConfig,
                      rays: Rays | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per solution: the weighted normal matrix and gradient of the data term, the map's sigma_y and
    whether enough points lie on the map.

    One product of the weighted rows [Jacobian; residual] with themselves gives every sum at once:
    the normal matrix, the gradient, the weighted squared residual, the weight sum (the z row is
    all ones) and the weighted squared slope along Y (the y row is -dz/dy).
    """
    q = _turned(pts_t, theta)
    h, hx, hy, on = cells.height_grad(*_lookup(cells, q, theta, offsets))
    enough = on.sum(axis=1) >= cfg.min_points
    px, py, pz = q[:, 0], q[:, 1], q[:, 2]
    rows = np.empty((theta.shape[0], N_PARAMS + 1, pts_t.shape[1]))
    np.negative(hy, out=rows[:, 0])
    rows[:, 1] = 1.0
    np.multiply(hy, pz, out=rows[:, 2])
    rows[:, 2] += py
    np.multiply(hx, pz, out=rows[:, 3])
    np.add(rows[:, 3], px, out=rows[:, 3])
    np.negative(rows[:, 3], out=rows[:, 3])
    np.multiply(hx, py, out=rows[:, 4])
    rows[:, 4] -= hy * px
    r = rows[:, N_PARAMS]
    np.subtract(pz + theta[:, 1:2], h, out=r)
    prec = _point_weights(rays, hx, hy, on)
    u = r / cfg.robust_scale_m
    u *= u
    u *= prec
    wgt = prec / (1.0 + u)
    m = (rows * wgt[:, None, :]) @ rows.transpose(0, 2, 1)
    w_sum, wr2 = m[:, 1, 1], m[:, N_PARAMS, N_PARAMS]
    s2 = np.maximum(wr2 / np.maximum(w_sum - N_PARAMS, 1), 1e-8)
    scale = np.minimum(1.0, cfg.effective_points / np.maximum(w_sum, 1e-300)) / s2
    a = m[:, :N_PARAMS, :N_PARAMS] * scale[:, None, None]
    g = m[:, :N_PARAMS, N_PARAMS] * scale[:, None]
    return a, g, _map_sigma_m(m[:, 0, 0], w_sum, cfg.map_height_error_m), enough


def _final_costs(pts_t: np.ndarray, cells: GridCells, theta: np.ndarray, offsets: tuple[float, float],
                 cfg: DenseConfig, rays: Rays | None = None) -> list[PointCosts | None]:
    """Per solution at its final parameters: (data cost, s2, per-point cost); None: too few on the map."""
    q = _turned(pts_t, theta)
    if rays is None:
        h, on = cells.height(*_lookup(cells, q, theta, offsets))
        prec = on.astype(float)
    else:
        h, hx, hy, on = cells.height_grad(*_lookup(cells, q, theta, offsets))
        prec = _point_weights(rays, hx, hy, on)
    n = on.sum(axis=1)
    r = q[:, 2] + theta[:, 1:2] - h
    u = r / cfg.robust_scale_m
    uu = u * u * prec
    wgt = prec / (1.0 + uu)
    s2 = np.maximum(np.einsum("sn,sn->s", wgt, r * r) / np.maximum(wgt.sum(axis=1) - N_PARAMS, 1), 1e-8)
    cost = np.log1p(uu)
    data = (cost * on).sum(axis=1) / np.maximum(n, 1) * (cfg.robust_scale_m**2 * cfg.effective_points)
    cost[~on] = np.nan
    return [(float(d), float(s), c) if k >= cfg.min_points else None
            for d, s, c, k in zip(data, s2, cost, n, strict=True)]


def _map_sigma_m(w_slope2: np.ndarray, w_sum: np.ndarray, height_error_m: float) -> np.ndarray:
    """map_sigma_m from the sums: weighted squared slope along Y and weight sum (per solution)."""
    if height_error_m <= 0:
        return np.zeros(np.shape(w_sum))
    sigma: np.ndarray = height_error_m / np.maximum(np.sqrt(w_slope2 / np.maximum(w_sum, 1e-12)), 1e-3)
    return sigma


def map_sigma_m(hy: np.ndarray, wgt: np.ndarray, height_error_m: float) -> np.ndarray:
    """Y error a shared map height error causes: height error / weighted RMS slope along Y (last axis)."""
    return _map_sigma_m((wgt * hy * hy).sum(axis=-1), wgt.sum(axis=-1), height_error_m)
