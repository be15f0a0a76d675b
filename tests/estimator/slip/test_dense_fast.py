"""The dense matcher's fast path: the bilinear cell table and the batched fit give the oracle's answers."""

import dataclasses

import numpy as np
import pytest

from estimator.slip.grid_cells import GridCells
from estimator.slip.matchers.dense import DenseConfig
from estimator.slip.matching import get_matcher
from estimator.slip.refmap import ReferenceMap, RefMapConfig
from scenarios.reproduce.synthetic_terrain import matched_lines
from tests.estimator.slip.dense_reference import ReferenceDense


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


def _estimates(matcher, cases):
    out = []
    for rm, line, prior in cases:
        e = matcher.match(line, rm, prior)
        att = e.attitude
        out.append([e.y_m, e.sigma_m, e.z_m, *(dataclasses.astuple(att) if att else [np.nan] * 7)]
                   if e.valid else [np.nan] * 10)
    return np.array(out, dtype=float)


@pytest.fixture(scope="module")
def random_lines():
    """Seeded lines on three random terrains: +-1 deg attitude error, 3 mm noise, prior 10 cm off."""
    cases = []
    for seed in (31, 32, 33):
        rm, lines = matched_lines(300 + seed, seed, 12, 0.002, 0.003, 1.0, 0.1)
        cases += [(rm, line, prior) for line, prior, _ in lines]
    return cases


@pytest.mark.parametrize("config", [DenseConfig(), DenseConfig(starts=3, coarse_yaws=3, iterations=12),
                                    DenseConfig(map_height_error_m=0.0, min_points=300)])
def test_fast_dense_matcher_gives_the_oracles_estimates(random_lines, config):
    fast = _estimates(get_matcher("dense", config), random_lines)
    ref = _estimates(ReferenceDense(config), random_lines)
    assert np.array_equal(np.isnan(fast), np.isnan(ref))
    assert np.isfinite(fast[:, 0]).sum() >= 0.5 * len(random_lines)
    assert np.allclose(fast, ref, rtol=1e-9, atol=1e-10, equal_nan=True), np.nanmax(np.abs(fast - ref))


def test_fast_fit_attitude_gives_the_oracles_fit(random_lines):
    fast, ref = get_matcher("dense"), ReferenceDense()
    for rm, line, prior in random_lines[::6]:
        a, b = fast.fit_attitude(line, rm, prior), ref.fit_attitude(line, rm, prior)
        assert (a is None) == (b is None)
        if a is not None:
            assert np.allclose(dataclasses.astuple(a), dataclasses.astuple(b), rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("shape", [(1, 1), (6, 1), (1, 6)])
def test_a_grid_one_node_wide_has_no_cell(shape):
    cells = GridCells(np.zeros(shape), 0.0, 0.0, 0.01)
    assert not cells.covers(np.array([0.0, 0.004, 0.01]), np.array([0.0, 0.004, 0.01])).any()


def test_batched_fit_fails_and_freezes_each_start_as_the_oracle_does():
    """Starts that lose their points off a cropped map fail alone; the others end where they would."""
    import math

    from estimator.slip.matchers.dense_fit import fit_starts
    from estimator.slip.matching import valid_points
    from estimator.slip.refmap import smooth_line

    rm, lines = matched_lines(341, 41, 3, 0.002, 0.003, 1.0)
    line, prior, y_true = lines[-1]
    pts = smooth_line(valid_points(line, DenseConfig()), 9)
    far = float(np.quantile(pts[:, 1], 0.9)) + y_true
    rm.grid = np.where(rm.gy[None, :] > far, np.nan, rm.grid)  # the map ends under the line's far tenth
    on_at_truth = int(rm.covers(pts[:, 0] + prior.x_m, pts[:, 1] + y_true).sum())
    cfg = DenseConfig(min_points=on_at_truth - 10)  # a start 4 cm or more forward loses too many
    z_prior = prior.z_m + 0.5 * prior.d_cmd_m * math.tan(line.pitch_rad)
    starts = [(y_true + dy, prior.z_m, 0.0) for dy in (-0.03, 0.0, 0.08, 0.3, 0.01)]
    fast = fit_starts(pts, rm.cells, prior.x_m, starts, z_prior, cfg)
    oracle = ReferenceDense(cfg)
    ref = [oracle._refine(pts, rm, prior, st, z_prior) for st in starts]
    assert [f is None for f in fast] == [r is None for r in ref]
    assert any(f is None for f in fast) and sum(f is not None for f in fast) >= 2
    for f, r in zip(fast, ref, strict=True):
        if f is not None:
            assert np.allclose(f[1], r[1], rtol=0, atol=1e-10)
            assert np.allclose(f[0], r[0], rtol=1e-9) and np.isclose(f[3], r[3], rtol=1e-9)
            assert np.allclose(f[4], r[4], rtol=1e-7, atol=1e-14)
            assert np.array_equal(np.isnan(f[5]), np.isnan(r[5]))


def test_the_cell_table_follows_the_grid_and_the_grid_is_not_edited_in_place():
    rm = _holey_map(4)
    x, y = np.array([0.0, 0.1]), np.array([0.5, 0.6])
    rm.grid = np.full(rm.grid.shape, 0.25)
    h, on = rm.cells.height(*rm.cells.fractions(x / 0.01 + rm.cells.offsets(0, 0)[0],
                                                y / 0.01 + rm.cells.offsets(0, 0)[1]))
    assert on.all() and np.allclose(h, 0.25)
    with pytest.raises(ValueError, match="read-only"):
        rm.grid[3, 3] = 1.0
