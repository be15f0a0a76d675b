"""The reference map's bilinear cell table: the same heights, gradients and coverage as the grid's lookup."""

import numpy as np
import pytest

from estimator.slip.reference.grid_cells import GridCells
from estimator.slip.reference.refmap import ReferenceMap, RefMapConfig


def _holey_map(seed):
    """A random smooth grid with NaN holes, as a ReferenceMap without building one from lines."""
    rng = np.random.default_rng(seed)
    rm = ReferenceMap.__new__(ReferenceMap)
    rm.config = RefMapConfig(cell_m=0.01)
    rm.gx = -0.3 + 0.01 * np.arange(61)
    rm.gy = 0.2 + 0.01 * np.arange(83)
    xx, yy = np.meshgrid(rm.gx, rm.gy, indexing="ij")
    grid = 0.1 * np.sin(3 * xx + rng.uniform(0, 6)) * np.cos(5 * yy) + rng.normal(0, 0.002, xx.shape)
    grid[rng.random(grid.shape) < 0.08] = np.nan
    grid[:5] = np.nan
    rm.grid = grid
    return rm


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cell_table_reads_the_grid_as_the_bilinear_lookup_does(seed):
    rm = _holey_map(seed)
    rng = np.random.default_rng(10 + seed)
    x = rng.uniform(-0.4, 0.4, 4000)  # beyond the grid on both sides
    y = rng.uniform(0.1, 1.1, 4000)
    z, zx, zy, inside = rm.height_grad_raw(x, y)
    want = inside & np.isfinite(z)
    cells = rm.cells
    ox, oy = cells.offsets(0.0, 0.0)
    h, hx, hy, on = cells.height_grad(*cells.fractions(x / 0.01 + ox, y / 0.01 + oy))
    assert 0.2 < want.mean() < 0.9  # both kinds of query occur
    assert np.array_equal(on, want)
    assert np.array_equal(cells.covers(x, y), rm.covers(x, y))
    for fast, ref in ((h, z), (hx, zx), (hy, zy)):
        assert np.allclose(fast[on], ref[on], rtol=0, atol=1e-12)
    assert (h[~on] == 0).all() and (hx[~on] == 0).all() and (hy[~on] == 0).all()
    h2, on2 = cells.height(*cells.fractions(x / 0.01 + ox, y / 0.01 + oy))
    assert np.array_equal(on2, on) and np.array_equal(h2, h)


def test_cell_table_takes_nan_and_far_queries_as_off_the_map():
    cells = _holey_map(0).cells
    x = np.array([np.nan, 0.0, 1e9, -1e9, 0.0, np.inf])
    y = np.array([0.5, np.nan, 0.5, 0.5, -np.inf, 0.5])
    assert not cells.covers(x, y).any()


@pytest.mark.parametrize("shape", [(1, 1), (6, 1), (1, 6)])
def test_a_grid_one_node_wide_has_no_cell(shape):
    cells = GridCells(np.zeros(shape), 0.0, 0.0, 0.01)
    assert not cells.covers(np.array([0.0, 0.004, 0.01]), np.array([0.0, 0.004, 0.01])).any()


def test_the_cell_table_follows_the_grid_and_the_grid_is_not_edited_in_place():
    rm = _holey_map(4)
    x, y = np.array([0.0, 0.1]), np.array([0.5, 0.6])
    rm.grid = np.full(rm.grid.shape, 0.25)
    h, on = rm.cells.height(*rm.cells.fractions(x / 0.01 + rm.cells.offsets(0, 0)[0],
                                                y / 0.01 + rm.cells.offsets(0, 0)[1]))
    assert on.all() and np.allclose(h, 0.25)
    with pytest.raises(ValueError, match="read-only"):
        rm.grid[3, 3] = 1.0
