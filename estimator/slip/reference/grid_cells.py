"""The reference map's height grid as a table of bilinear cells: one gather per query, no NaN fill.

``ReferenceMap.height_grad_raw`` reads the four corner nodes of each query's cell and blends them;
a matcher that evaluates the map thousands of times per line pays for the four gathers and the
NaN handling at every call. Here each cell's bilinear polynomial

    z = c0 + c1 tx + c2 ty + c3 tx ty        (tx, ty in [0, 1] across the cell)

is stored once, with a flag for the cells whose four nodes all hold a height, and the table is
padded by one empty cell on every side, so an index clipped into the table is always a valid
lookup. The heights and gradients equal ``height_grad_raw``'s to rounding where the grid covers
the query; where it does not, the flag is False and the values are 0 (finite: no NaN to mask).
"""

from __future__ import annotations

import numpy as np

CellLookup = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Flat cell index and the in-cell fractions (tx, ty) of queries."""


class GridCells:
    """Bilinear coefficients and coverage of every cell of a regular height grid (padded by one cell)."""

    def __init__(self, grid: np.ndarray, x0_m: float, y0_m: float, cell_m: float) -> None:
        nx, ny = grid.shape  # a grid one node wide has no cell: every lookup is off the map
        fin = np.isfinite(grid)
        ok = fin[:-1, :-1] & fin[1:, :-1] & fin[:-1, 1:] & fin[1:, 1:]
        g = np.where(fin, grid, 0.0)
        z00, z10, z01, z11 = g[:-1, :-1], g[1:, :-1], g[:-1, 1:], g[1:, 1:]
        # padded cell (i, j) is the grid's cell (i - 1, j - 1); rows/columns 0 and n are empty
        coef = np.zeros((nx + 1, ny + 1, 4))
        inner = coef[1:nx, 1:ny]
        inner[..., 0] = z00
        np.subtract(z10, z00, out=inner[..., 1])
        np.subtract(z01, z00, out=inner[..., 2])
        inner[..., 3] = (z11 - z01) - inner[..., 1]
        inner[~ok] = 0.0
        self._coef = coef.reshape(-1, 4)
        self._ok = np.zeros((nx + 1, ny + 1), dtype=bool)
        self._ok[1:nx, 1:ny] = ok
        self._ok = self._ok.ravel()
        self._nx, self._ny = nx, ny
        self.cell_m = float(cell_m)
        self.x0_m, self.y0_m = float(x0_m), float(y0_m)

    def update(self, grid: np.ndarray, i0: int, i1: int, j0: int, j1: int) -> None:
        """Recompute the cells touching grid nodes [i0, i1) x [j0, j1) after those nodes changed."""
        nx, ny = self._nx, self._ny
        a0, a1 = max(i0 - 1, 0), min(i1, nx - 1)  # grid cells (a, b) with a node in the block
        b0, b1 = max(j0 - 1, 0), min(j1, ny - 1)
        if a1 <= a0 or b1 <= b0:
            return
        g = grid[a0:a1 + 1, b0:b1 + 1]
        fin = np.isfinite(g)
        ok = fin[:-1, :-1] & fin[1:, :-1] & fin[:-1, 1:] & fin[1:, 1:]
        g = np.where(fin, g, 0.0)
        z00, z10, z01, z11 = g[:-1, :-1], g[1:, :-1], g[:-1, 1:], g[1:, 1:]
        coef = np.stack([z00, z10 - z00, z01 - z00, (z11 - z01) - (z10 - z00)], axis=-1)
        coef[~ok] = 0.0
        table = self._coef.reshape(nx + 1, ny + 1, 4)
        table[a0 + 1:a1 + 1, b0 + 1:b1 + 1] = coef
        self._ok.reshape(nx + 1, ny + 1)[a0 + 1:a1 + 1, b0 + 1:b1 + 1] = ok

    def fractions(self, fx: np.ndarray, fy: np.ndarray) -> CellLookup:
        """Flat cell index and in-cell fractions of queries in grid units plus one: fx = (x - x0) / cell + 1.

        fx and fy may have different shapes that broadcast (a row of X and a column of Y shifts):
        each axis is resolved at its own shape.
        """
        fx = np.fmin(np.fmax(fx, 0.0), self._nx)  # fmax takes NaN to 0: an empty cell
        fy = np.fmin(np.fmax(fy, 0.0), self._ny)
        ix = fx.astype(np.intp)
        iy = fy.astype(np.intp)
        return ix * (self._ny + 1) + iy, fx - ix, fy - iy

    def offsets(self, dx_m: float, dy_m: float) -> tuple[float, float]:
        """(ox, oy) such that fx = x_local / cell + ox for points x_local + dx_m (and so for Y)."""
        return (dx_m - self.x0_m) / self.cell_m + 1.0, (dy_m - self.y0_m) / self.cell_m + 1.0

    def height(self, k: np.ndarray, tx: np.ndarray, ty: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Height at cells k, fractions (tx, ty), and the coverage flag (False: height 0, not covered)."""
        c = self._coef.take(k, axis=0)
        c0, c1, c2, c3 = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
        return c0 + tx * c1 + ty * (c2 + tx * c3), self._ok.take(k)

    def height_grad(self, k: np.ndarray, tx: np.ndarray,
                    ty: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Height, dz/dx, dz/dy and the coverage flag at cells k, fractions (tx, ty) (0 where not covered)."""
        c = self._coef.take(k, axis=0)
        c0, c1, c2, c3 = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
        along_y = c2 + tx * c3
        along_x = c1 + ty * c3
        inv = 1.0 / self.cell_m
        return c0 + tx * c1 + ty * along_y, along_x * inv, along_y * inv, self._ok.take(k)

    def covers(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """True where the grid has a height at (x, y) (the same test as a finite ReferenceMap.height)."""
        ox, oy = self.offsets(0.0, 0.0)
        k, _, _ = self.fractions(np.asarray(x_m, dtype=float) / self.cell_m + ox,
                                 np.asarray(y_m, dtype=float) / self.cell_m + oy)
        covered: np.ndarray = self._ok.take(k)
        return covered
