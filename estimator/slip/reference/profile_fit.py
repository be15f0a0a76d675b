"""Local quadratic regression of crossing profiles: each reference-map node from the crossings around it.

Along Y the standing sweep's crossings lie 5 mm (near) to several cm (far) apart, so a node
interpolated between its two neighbouring crossings carries one crossing's range noise. A quadratic
in Y fitted by weighted least squares (tricube weights) over the ``crossings`` nearest on each side
averages that noise over many crossings, and it is unbiased for any terrain that is locally
quadratic over the window: the odd terms cancel at the centre and the slope along Y that the
matcher measures travel with is kept. Where the terrain is not (a rock rim, a step, an occlusion
edge) the fit's residual is large; such a node keeps the linear interpolation.
"""

from __future__ import annotations

import numpy as np

_DEG = 2
"""Degree of the local polynomial in Y."""
_CHUNK_NODES = 400_000
"""Nodes x crossings fitted at a time (bounds the memory of the window arrays)."""
_MISFIT_FLOOR_M = 1e-6
"""Residual RMS always accepted (noise-free maps: a median of zero would reject round-off)."""


def _window(py: np.ndarray, pz: np.ndarray, gy: np.ndarray,
            k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The k crossings below and above each node of each row: offsets d (rows, nodes, 2k), heights, mask."""
    n_fin = np.isfinite(py).sum(1)
    key = np.where(np.isnan(py), np.inf, py)
    first_above = np.stack([np.searchsorted(r, gy, side="right") for r in key])
    idx = first_above[:, :, None] + np.arange(-k, k)[None, None, :]
    ok = (idx >= 0) & (idx < n_fin[:, None, None])
    idc = np.clip(idx, 0, py.shape[1] - 1)
    rows = np.arange(py.shape[0])[:, None, None]
    d = np.where(ok, py[rows, idc] - gy[None, :, None], 0.0)
    return d, np.where(ok, pz[rows, idc], 0.0), ok


def _fit_rows(py: np.ndarray, pz: np.ndarray, gy: np.ndarray, k: int,
              max_gap_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Fitted height and weighted residual RMS at every node of these rows (NaN where not fitted)."""
    d, z, ok = _window(py, pz, gy, k)
    ad = np.where(ok, np.abs(d), 0.0)
    span = ad.max(axis=2, keepdims=True) * (1 + 1e-9) + 1e-12
    w = np.where(ok, np.clip(1 - (ad / span) ** 3, 0.0, None) ** 3, 0.0)
    u = d / span  # the window scaled to [-1, 1]: a well-conditioned fit, the same intercept
    powers = [np.ones_like(u)]
    for _ in range(2 * _DEG):
        powers.append(powers[-1] * u)
    s = [(w * p).sum(2) for p in powers]
    t = [(w * z * p).sum(2) for p in powers[: _DEG + 1]]
    a = np.stack([np.stack([s[i + j] for j in range(_DEG + 1)], -1) for i in range(_DEG + 1)], -2)
    good = (np.count_nonzero(w > 0, axis=2) > _DEG) & (np.abs(np.linalg.det(a)) > 1e-9 * s[0] ** (_DEG + 1))
    a[~good] = np.eye(_DEG + 1)
    coef = np.linalg.solve(a, np.stack(t, -1)[..., None])[..., 0]
    pred = sum(coef[..., i, None] * powers[i] for i in range(_DEG + 1))
    rms = np.sqrt((w * (z - pred) ** 2).sum(2) / np.maximum(s[0], 1e-300))
    below, above = -d[:, :, k - 1], d[:, :, k]
    inside = ok[:, :, k - 1] & ok[:, :, k] & (below >= 0) & (above >= 0) & (below + above <= max_gap_m)
    keep = good & inside
    return np.where(keep, coef[..., 0], np.nan), np.where(keep, rms, np.nan)


def fit_profiles(py: np.ndarray, pz: np.ndarray, gy: np.ndarray, crossings: int, max_gap_m: float,
                 misfit_ratio: float) -> np.ndarray:
    """Heights (rows, len(gy)) of the local quadratic over ``crossings`` crossings on each side of a node.

    py, pz (rows, lines): one crossing profile per row, sorted by Y, NaN at the end. NaN where the
    node lies outside the profile, across a gap wider than ``max_gap_m``, or where the fit's residual
    RMS exceeds ``misfit_ratio`` times its median over the map (the terrain not quadratic there).
    """
    step = max(1, _CHUNK_NODES // max(gy.size * 2 * crossings, 1))
    parts = [_fit_rows(py[i:i + step], pz[i:i + step], gy, crossings, max_gap_m)
             for i in range(0, py.shape[0], step)]
    height = np.concatenate([p[0] for p in parts])
    rms = np.concatenate([p[1] for p in parts])
    fitted = np.isfinite(rms)
    if not fitted.any():
        return height
    limit = misfit_ratio * float(np.median(rms[fitted])) + _MISFIT_FLOOR_M
    return np.where(fitted & (rms <= limit), height, np.nan)
