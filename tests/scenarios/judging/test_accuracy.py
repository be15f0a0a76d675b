"""The point error (equation 2) and the mesh measure (section 4.2)."""

import time

import numpy as np
import pytest

from estimator.errors import NoEstimate
from estimator.geometry.region import Region
from scenarios.judging.accuracy import ErrorSummary, MeshReference, point_error, point_error_summary


def surface(x, y):
    """A smooth terrain height (m)."""
    return 0.05 * np.sin(2.0 * x) * np.cos(1.5 * y) + 0.02 * y


def sample(rng, n, x=(-1.5, 1.0), y=(0.8, 3.2), dz=0.0):
    """n points on the surface, uniformly in a rectangle, shifted by dz."""
    px = rng.uniform(*x, n)
    py = rng.uniform(*y, n)
    return np.column_stack([px, py, surface(px, py) + dz])


def test_point_error_is_euclidean():
    est = np.array([[3.0, 4.0, 0.0], [1.0, 1.0, 1.0]])
    true = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    np.testing.assert_allclose(point_error(est, true), [5.0, 0.0])
    s = point_error_summary(est, true)
    assert (s.mean, s.max, s.n) == (2.5, 5.0, 2)
    assert s.std == pytest.approx(2.5)
    assert s.as_mm()["mean_mm"] == pytest.approx(2500.0)
    assert ErrorSummary.of(np.array([])).n == 0


def test_same_surface_gives_about_zero_and_offset_gives_offset():
    rng = np.random.default_rng(11)
    ref = MeshReference.from_points(sample(rng, 30000))
    same = ref.mesh_errors(sample(rng, 5000))
    assert same.n_measured > 3300  # the region is 70 % of the sampled area
    assert same.summary().mean < 0.3e-3
    shifted = ref.mesh_errors(sample(rng, 5000, dz=0.020))
    assert shifted.summary().mean == pytest.approx(0.020, abs=0.3e-3)
    assert shifted.mean_signed == pytest.approx(0.020, abs=0.3e-3)
    assert shifted.summary().std < 0.3e-3


def test_points_outside_region_or_mesh_are_not_counted():
    rng = np.random.default_rng(12)
    ref = MeshReference.from_points(sample(rng, 5000, x=(-1.5, 0.0)))  # mesh covers X < 0 only
    inside = sample(rng, 300, x=(-1.2, -0.1), y=(1.1, 2.9), dz=0.01)
    off_mesh = sample(rng, 200, x=(0.2, 0.7), y=(1.1, 2.9))  # in the region, no mesh there
    off_region = sample(rng, 100, x=(-1.2, -0.1), y=(3.1, 3.5))  # meshed? no: beyond Y 3 + margin
    far = np.array([[np.nan, 2.0, 0.0], [-5.0, 2.0, 0.0]])
    res = ref.mesh_errors(np.vstack([inside, off_mesh, off_region, far]))
    assert res.n_measured == 300 and res.n_total == 602
    np.testing.assert_array_equal(res.index, np.arange(300))
    np.testing.assert_allclose(res.errors, 0.01, atol=2e-3)
    wide = ref.mesh_errors(inside, region=Region(-1.2, -0.6, 1.0, 3.0))
    assert wide.n_measured == int(np.sum(inside[:, 0] <= -0.6))


def test_degenerate_reference_raises_no_estimate():
    with pytest.raises(NoEstimate):
        MeshReference.from_points(np.array([[0.0, 2.0, 0.0], [0.1, 2.0, 0.0]]))
    with pytest.raises(NoEstimate):
        MeshReference.from_points(np.column_stack([np.linspace(-1, 0, 10), np.full(10, 2.0), np.zeros(10)]))


def test_mesh_measure_is_fast_for_100k_points():
    rng = np.random.default_rng(13)
    ref = MeshReference.from_points(sample(rng, 50000))
    pts = sample(rng, 100_000)
    t0 = time.perf_counter()
    res = ref.mesh_errors(pts)
    elapsed = time.perf_counter() - t0
    assert res.n_measured > 65_000
    assert elapsed < 3.0  # measured about 0.05 s; generous for a shared machine


def test_trifinder_agrees_with_scipy_find_simplex():
    from scipy.spatial import Delaunay

    from scenarios.judging.trifinder import TriFinder

    rng = np.random.default_rng(14)
    tri = Delaunay(rng.uniform(0.0, 1.0, (2000, 2)))
    queries = np.vstack([rng.uniform(-0.2, 1.2, (5000, 2)), tri.points])
    found = TriFinder(tri.points, tri.simplices).find(queries)
    expected = tri.find_simplex(queries)
    np.testing.assert_array_equal(found < 0, expected < 0)
    random_part = slice(0, 5000)
    inside = found[random_part] >= 0
    assert (found[random_part][inside] == expected[random_part][inside]).all()
    vertex_ids = np.arange(len(tri.points))
    # a vertex may be reported in any of its triangles
    assert (tri.simplices[found[5000:]] == vertex_ids[:, None]).any(axis=1).all()
