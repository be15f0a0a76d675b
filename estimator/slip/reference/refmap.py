"""Reference map of paper section 5: the standing rover's scan lines, crossing profiles and a height grid."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter, median_filter

from estimator.errors import ConfigError
from estimator.slip.reference.grid_cells import GridCells
from estimator.slip.reference.profile_fit import fit_profiles
from estimator.validation import (
    BadValueError,
    Validated,
    check_integer,
    check_number,
    custom,
    number,
    numbers,
    show,
)

_PAD = 5.0e3
_ROW = 1.0e4
_WINDOW_SLACK_M = 1e-6
"""profiles(y_window): extra margin so rounding cannot admit a gap of exactly max_gap_y_m."""


@dataclass(frozen=True, eq=False)
class LevelLine:
    """One scan line as points (N, 3) in the rover's level frame at the line's time (NaN rows: no echo)."""

    t_s: float
    points: np.ndarray
    tilt_rad: float
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    attitude_steady: bool = True


def _odd_window(value: Any) -> int:
    """A smoothing window: an odd number of points (1: no smoothing)."""
    n = check_integer(value, 1)
    if n % 2 == 0:
        raise BadValueError(f"{n!r} is not allowed; allowed: an odd integer >= 1")
    return n


def _gap_ratio(value: Any) -> float:
    """0 (off) or a ratio above 1."""
    r = check_number(value)
    if r != 0 and r <= 1:
        raise BadValueError(f"{show(value)} is out of range; allowed 0 (off) or 1 < value")
    return r


def _crossings(value: Any) -> int:
    """0 (linear interpolation only) or 2..32 crossings a side."""
    k = check_integer(value, 0, 32)
    if k == 1:
        raise BadValueError(f"{k!r} is out of range; allowed 0 (off) or 2 <= value <= 32")
    return k


@dataclass(frozen=True)
class RefMapConfig(Validated):
    """How the reference map is resampled."""

    cell_m: float = number(0.01, 0.0, 0.2, lo_open=True, doc="grid spacing")
    max_gap_x_m: float = number(0.25, 0.0, None, lo_open=True)
    max_gap_y_m: float = number(0.35, 0.0, None, lo_open=True)
    limit_m: float = number(8.0, 0.0, None, lo_open=True)
    smooth_points: int = custom(7, _odd_window, schema={"type": "integer", "minimum": 1},
                                doc="points of the along-line smoothing window (odd)")
    occlusion_gap_ratio: float = custom(2.5, _gap_ratio, schema={"type": "number", "minimum": 0})
    """Grid nodes in a Y gap between crossings wider than this times the local median gap stay empty:
    ground the standing rover did not see (the shadow behind a bump) is not invented; 0 turns it off."""
    grid_smooth_m: tuple[float, float] = numbers((0.01, 0.01), 2, 0.0, 0.5)
    """Gaussian sigma (X, Y) of the NaN-aware grid smoothing, across lines too; (0, 0) turns it off."""
    profile_crossings: int = custom(8, _crossings, schema={"type": "integer", "minimum": 0, "maximum": 32})
    """Crossings on each side of a grid node that its local quadratic in Y is fitted to (profile_fit);
    0: linear interpolation between the two neighbouring crossings only."""
    profile_misfit_ratio: float = number(3.0, 1.0, None)
    """A node whose fit leaves a residual RMS above this times the map's median keeps the linear
    interpolation (the terrain is not locally quadratic there: a rock rim, a step)."""


def _flat_rows(xp: np.ndarray) -> np.ndarray:
    """Rows of xp (R, N) laid end to end with a per-row offset (NaN padding moved up): one sorted array."""
    off = (np.arange(xp.shape[0]) * _ROW)[:, None]
    flat: np.ndarray = (np.where(np.isnan(xp), _PAD, xp) + off).ravel()
    return flat


def _rowwise_interp(
    xp: np.ndarray,
    fps: list[np.ndarray],
    xq: np.ndarray,
    max_gap: float,
    flat: np.ndarray | None = None,
    row_ids: np.ndarray | None = None,
) -> list[np.ndarray]:
    """Interpolate each row's (xp, fp) at that row's queries xq (R, Q); NaN outside or across gaps.

    xp (R, N) rows sorted ascending, padded with NaN at the end; ``flat`` is _flat_rows(xp) if known;
    with ``row_ids`` the rows of xq are those rows of xp (a subset), else all of them in order.
    """
    n = xp.shape[1]
    rid = np.arange(xp.shape[0]) if row_ids is None else np.asarray(row_ids)
    if flat is None:
        flat = _flat_rows(xp)
    q = (xq + (rid * _ROW)[:, None]).ravel()
    i1 = np.clip(np.searchsorted(flat, q, side="right"), 1, flat.size - 1)
    i0 = i1 - 1
    row_of_q = np.repeat(rid, xq.shape[1])
    gap = flat[i1] - flat[i0]
    ok = (i0 // n == row_of_q) & (i1 // n == row_of_q) & (gap <= max_gap) & (gap > 0) & (q >= flat[i0])
    w = np.where(ok, (q - flat[i0]) / np.where(gap > 0, gap, 1.0), np.nan)
    out = []
    for fp in fps:
        f = fp.ravel()
        out.append((f[i0] + w * (f[i1] - f[i0])).reshape(xq.shape))
    return out


def smooth_line(points: np.ndarray, window: int, max_jump_m: float = 0.05) -> np.ndarray:
    """Moving average of each point with its neighbours along the line (same echo surface only)."""
    p = np.asarray(points, dtype=float)
    if window <= 1:
        return p
    fin = np.isfinite(p).all(axis=1)
    pt = np.where(fin, p.T, 0.0)  # (3, N), zero where there is no echo
    acc = pt.copy()
    cnt = fin.astype(float)
    n = len(p)
    for o in range(1, min(window // 2, n - 1) + 1):  # a line shorter than the window: its own length
        d = pt[:, o:] - pt[:, : n - o]
        d *= d
        near = np.sqrt(d.sum(axis=0)) < max_jump_m * o
        near &= fin[o:]
        near &= fin[: n - o]
        # a near pair counts from both ends: each point gains the other (the later one first)
        acc[:, o:] += pt[:, : n - o] * near
        cnt[o:] += near
        acc[:, : n - o] += pt[:, o:] * near
        cnt[: n - o] += near
    return np.where(fin[:, None], (acc / np.maximum(cnt, 1.0)).T, np.nan)


_GAP_WINDOW = 9
"""How many neighbouring gaps of one profile (between consecutive crossings) give its local median gap."""


def _in_wide_gaps(py: np.ndarray, gy: np.ndarray, ratio: float) -> np.ndarray:
    """Mask (len(py), len(gy)): grid nodes inside a profile gap wider than ratio x the local median gap."""
    gaps = np.diff(py, axis=1)
    fin = np.isfinite(gaps)
    if not fin.any():
        return np.zeros((py.shape[0], gy.size), dtype=bool)
    last = np.maximum.accumulate(np.where(fin, np.arange(gaps.shape[1]), 0), axis=1)
    held = np.take_along_axis(gaps, last, axis=1)  # the NaN tail holds the row's last gap
    local = median_filter(np.nan_to_num(held, nan=np.inf), size=(1, _GAP_WINDOW), mode="nearest")
    wide = fin & (gaps > ratio * local)
    key = np.where(np.isnan(py), np.inf, py)
    j = np.stack([np.searchsorted(k, gy, side="right") for k in key]) - 1
    inside = (j >= 0) & (j < gaps.shape[1])
    across: np.ndarray = inside & np.take_along_axis(wide, np.clip(j, 0, gaps.shape[1] - 1), axis=1)
    return across


def _smooth_grid(grid: np.ndarray, sigma_cells: np.ndarray) -> np.ndarray:
    """NaN-aware Gaussian smoothing (normalised convolution); empty nodes stay empty."""
    if not (sigma_cells > 0).any():
        return grid
    have = np.isfinite(grid)
    num = gaussian_filter(np.where(have, grid, 0.0), sigma_cells, mode="constant")
    den = gaussian_filter(have.astype(float), sigma_cells, mode="constant")
    smoothed: np.ndarray = np.where(have, num / np.maximum(den, 1e-12), np.nan)
    return smoothed


def _pack(arrays: list[np.ndarray], width: int) -> np.ndarray:
    """Stack 1-D arrays into (R, width), NaN padded."""
    out = np.full((len(arrays), width), np.nan)
    for i, a in enumerate(arrays):
        out[i, : a.size] = a
    return out


class ReferenceMap:
    """The standing rover's tilt sweep, queried through crossing profiles (Figure 12) and a height grid."""

    def __init__(self, xs: np.ndarray, ys: np.ndarray, zs: np.ndarray, config: RefMapConfig) -> None:
        self.config = config
        self._x, self._y, self._z = xs, ys, zs
        self._flat_x = _flat_rows(xs)
        self._y_lo = np.where(np.isnan(ys), np.inf, ys).min(axis=1)
        self._y_hi = np.where(np.isnan(ys), -np.inf, ys).max(axis=1)
        self._build_grid()

    @classmethod
    def from_lines(cls, lines: Sequence[LevelLine | np.ndarray],
                   config: RefMapConfig | None = None) -> ReferenceMap:
        """Store reference lines (LevelLine or (N, 3) arrays), each sorted along X."""
        config = config or RefMapConfig()
        per = []
        for line in lines:
            p = smooth_line(np.asarray(getattr(line, "points", line), dtype=float), config.smooth_points)
            p = p[np.isfinite(p).all(axis=1) & (np.abs(p) < config.limit_m).all(axis=1)]
            if len(p) >= 2:
                per.append(p[np.argsort(p[:, 0], kind="stable")])
        if not per:
            raise ConfigError("ReferenceMap.from_lines: no line with at least 2 valid points")
        width = max(len(p) for p in per)
        xs, ys, zs = (_pack([p[:, k] for p in per], width) for k in range(3))
        return cls(xs, ys, zs, config)

    @property
    def n_lines(self) -> int:
        """Number of stored reference lines."""
        return int(self._x.shape[0])

    def profiles(
        self, x_query: np.ndarray, y_window: tuple[float, float] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Y-Z crossing profiles at X = x_query (Q,): arrays (Q, lines) sorted by Y, NaN where no crossing.

        With ``y_window`` (lo, hi) only the lines reaching within max_gap_y_m of it are crossed: the
        profiles then interpolate exactly as the full ones at any Y inside the window (a line farther
        off could only bound a gap wider than max_gap_y_m).
        """
        xq = np.atleast_1d(np.asarray(x_query, dtype=float))
        rows = None
        if y_window is not None:
            margin = self.config.max_gap_y_m + _WINDOW_SLACK_M
            keep = (self._y_hi >= y_window[0] - margin) & (self._y_lo <= y_window[1] + margin)
            rows = None if keep.all() else np.flatnonzero(keep)
        n_rows = self.n_lines if rows is None else rows.size
        by_x = np.argsort(xq, kind="stable")  # sorted keys: searchsorted resumes from the last hit
        grid = np.broadcast_to(xq[by_x][None, :], (n_rows, xq.size))
        y, z = _rowwise_interp(self._x, [self._y, self._z], grid, self.config.max_gap_x_m, self._flat_x, rows)
        back = np.argsort(by_x)
        y, z = y.T[back], z.T[back]
        order = np.argsort(np.where(np.isnan(y), np.inf, y), axis=1, kind="stable")
        return np.take_along_axis(y, order, axis=1), np.take_along_axis(z, order, axis=1)

    def _build_grid(self) -> None:
        """Resample the profiles at every grid column onto a regular (x, y) grid (local quadratic in Y)."""
        c = self.config.cell_m
        fin = np.isfinite(self._x)
        x0, x1 = np.floor(self._x[fin].min() / c) * c, np.ceil(self._x[fin].max() / c) * c
        y0, y1 = np.floor(np.nanmin(self._y) / c) * c, np.ceil(np.nanmax(self._y) / c) * c
        self.gx = x0 + c * np.arange(round((x1 - x0) / c) + 1)
        self.gy = y0 + c * np.arange(round((y1 - y0) / c) + 1)
        py, pz = self.profiles(self.gx)
        rows = np.broadcast_to(self.gy[None, :], (self.gx.size, self.gy.size))
        (grid,) = _rowwise_interp(py, [pz], rows, self.config.max_gap_y_m)
        if self.config.profile_crossings > 0:
            fit = fit_profiles(py, pz, self.gy, self.config.profile_crossings, self.config.max_gap_y_m,
                               self.config.profile_misfit_ratio)
            grid = np.where(np.isfinite(fit), fit, grid)
        if self.config.occlusion_gap_ratio > 0:
            grid[_in_wide_gaps(py, self.gy, self.config.occlusion_gap_ratio)] = np.nan
        self.grid = _smooth_grid(grid, np.asarray(self.config.grid_smooth_m, dtype=float) / c)

    @property
    def grid(self) -> np.ndarray:
        """Heights (len(gx), len(gy)) on the regular grid, NaN where empty; read-only."""
        return self._grid

    @grid.setter
    def grid(self, heights: np.ndarray) -> None:
        """Set the grid and rebuild its cell table (``cells``), so the two never disagree."""
        heights = np.array(heights, dtype=float)  # a copy: the caller's array stays writable
        heights.flags.writeable = False  # an edit in place would leave the cell table stale
        self._grid = heights
        self.cells = GridCells(heights, float(self.gx[0]), float(self.gy[0]), self.config.cell_m)
        """The grid as a table of bilinear cells (grid_cells) for the matchers' lookups."""

    def set_nodes(self, i0: int, j0: int, heights: np.ndarray) -> None:
        """Write a block of grid heights at nodes (i0.., j0..) and update only the cells they touch."""
        block = np.asarray(heights, dtype=float)
        i1, j1 = i0 + block.shape[0], j0 + block.shape[1]
        self._grid.flags.writeable = True
        try:
            self._grid[i0:i1, j0:j1] = block
        finally:
            self._grid.flags.writeable = False
        self.cells.update(self._grid, i0, i1, j0, j1)

    def _cells(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Flat grid index of each query's lower-left corner, cell fractions and the covered mask.

        X and Y are resolved at their own shapes and meet only in the (broadcast) index and mask,
        so a grid of queries (x (1, N), y (S, 1)) costs N + S index computations, not N * S.
        """
        c = self.config.cell_m
        nx, ny = self.gx.size, self.gy.size
        fx = (np.asarray(x, dtype=float) - self.gx[0]) / c
        fy = (np.asarray(y, dtype=float) - self.gy[0]) / c
        in_x = (fx >= 0) & (fx <= nx - 1)  # False for NaN (comparisons with NaN do not warn)
        in_y = (fy >= 0) & (fy <= ny - 1)
        fx = np.where(in_x, fx, 0.0)
        fy = np.where(in_y, fy, 0.0)
        ix = np.minimum(fx.astype(np.intp), nx - 2)
        iy = np.minimum(fy.astype(np.intp), ny - 2)
        return ix * ny + iy, fx - ix, fy - iy, in_x & in_y

    def _corners(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Grid heights at the four corners z00, z10, z01, z11 of the cells with flat index k."""
        g = self.grid.ravel()
        ny = self.gy.size
        return g.take(k), g.take(k + ny), g.take(k + 1), g.take(k + (ny + 1))

    def height_grad(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference height z(x, y) and its gradient (dz/dx, dz/dy); NaN where not covered."""
        z, dzdx, dzdy, inside = self.height_grad_raw(x, y)
        nan = ~inside
        return np.where(nan, np.nan, z), np.where(nan, np.nan, dzdx), np.where(nan, np.nan, dzdy)

    def height_grad_raw(self, x: np.ndarray,
                        y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """height_grad without the NaN fill: (z, dz/dx, dz/dy, inside); values outside are meaningless.

        Inside the grid, all three are NaN together where a grid node is (the same four nodes).
        """
        k, tx, ty, inside = self._cells(x, y)
        z00, z10, z01, z11 = self._corners(k)
        dx0, dx1 = z10 - z00, z11 - z01
        a = z00 + tx * dx0
        b = z01 + tx * dx1
        ba = b - a
        c = self.config.cell_m
        return a + ty * ba, ((1 - ty) * dx0 + ty * dx1) / c, ba / c, inside

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Reference height z(x, y) by bilinear interpolation of the grid; NaN where not covered."""
        k, tx, ty, inside = self._cells(x, y)
        z00, z10, z01, z11 = self._corners(k)
        a = z00 + tx * (z10 - z00)
        b = z01 + tx * (z11 - z01)
        return np.where(inside, a + ty * (b - a), np.nan)

    def covers(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """True where the reference map has a height at (x, y): a finite ``height`` (read from the cells)."""
        return self.cells.covers(x, y)
