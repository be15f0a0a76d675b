"""Fast vectorised point location in a 2-D triangulation through a uniform grid of buckets.

scipy's ``Delaunay.find_simplex`` first builds per-simplex LAPACK transforms, which is slow and
erratic on a busy machine (seconds for 100k triangles); this locator needs only numpy.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


class TriFinder:
    """Finds the triangle containing each query point (-1 outside) for points (M,2), triangles (K,3)."""

    def __init__(self, points: np.ndarray, triangles: np.ndarray, cells_per_triangle: float = 1.0) -> None:
        self.points = np.asarray(points, dtype=float)
        self.triangles = np.asarray(triangles, dtype=np.int64)
        a, b, c = (self.points[self.triangles[:, i]] for i in range(3))
        self._origin = a
        self._inverse = _inverse_2x2(b - a, c - a)
        corners = np.stack([a, b, c], axis=1)
        lo, hi = corners.min(axis=1), corners.max(axis=1)
        self._lo = lo.min(axis=0)
        span = np.maximum(hi.max(axis=0) - self._lo, 1e-9)
        n_cells = max(len(self.triangles) * cells_per_triangle, 1.0)
        self._cell = float(np.sqrt(span[0] * span[1] / n_cells)) or 1e-9
        self._shape = np.maximum(np.ceil(span / self._cell).astype(np.int64), 1)
        self._build(lo, hi)

    def _cell_of(self, xy: np.ndarray) -> np.ndarray:
        """Integer (ix, iy) cell of positions, clipped to the grid."""
        idx = np.floor((xy - self._lo) / self._cell).astype(np.int64)
        return np.clip(idx, 0, self._shape - 1)

    def _build(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Bucket every triangle into the cells its bounding box overlaps."""
        c0, c1 = self._cell_of(lo), self._cell_of(hi)
        width = c1[:, 0] - c0[:, 0] + 1
        counts = width * (c1[:, 1] - c0[:, 1] + 1)
        tri = np.repeat(np.arange(len(counts)), counts)
        local = np.arange(len(tri)) - np.repeat(np.cumsum(counts) - counts, counts)
        w = width[tri]
        cell = (c0[tri, 1] + local // w) * self._shape[0] + c0[tri, 0] + local % w
        order = np.argsort(cell, kind="stable")
        self._bucket_tri = tri[order]
        self._bucket_start = np.searchsorted(cell[order], np.arange(self._shape[0] * self._shape[1] + 1))

    def find(self, xy: np.ndarray) -> np.ndarray:
        """Index of the triangle containing each (N,2) position; -1 where none does."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        out = np.full(len(xy), -1, dtype=np.int64)
        raw = np.floor((xy - self._lo) / self._cell)
        on_grid = np.all((raw >= 0) & (raw <= self._shape), axis=1) & np.isfinite(xy).all(axis=1)
        q = np.flatnonzero(on_grid)
        ij = np.clip(raw[q], 0, self._shape - 1).astype(np.int64)
        cell = ij[:, 1] * self._shape[0] + ij[:, 0]
        start, stop = self._bucket_start[cell], self._bucket_start[cell + 1]
        n = stop - start
        pt = np.repeat(q, n)
        cand = self._bucket_tri[np.repeat(start, n) + np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)]
        d = xy[pt] - self._origin[cand]
        w = np.einsum("nij,nj->ni", self._inverse[cand], d)
        inside = (w[:, 0] >= -_EPS) & (w[:, 1] >= -_EPS) & (w.sum(axis=1) <= 1.0 + _EPS)
        hits, first = np.unique(pt[inside], return_index=True)
        out[hits] = cand[inside][first]
        return out


def _inverse_2x2(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Inverses of the (K,2,2) matrices with columns u, v; nan rows for degenerate ones."""
    det = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.stack([np.stack([v[:, 1], -v[:, 0]], -1), np.stack([-u[:, 1], u[:, 0]], -1)], 1)
        inv = inv / det[:, None, None]
    inv[np.abs(det) < 1e-300] = np.nan
    return inv
