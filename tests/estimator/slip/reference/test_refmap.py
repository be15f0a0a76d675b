"""Reference map: crossing profiles, height grid and coverage against an analytic terrain."""

import numpy as np
import pytest

from bench.terrain.analytic import AnalyticTerrain, pose_on
from estimator.errors import ConfigError
from estimator.slip.reference.refmap import ReferenceMap, RefMapConfig, smooth_line
from scenarios.runners.synthetic_lines import Sensor, reference_lines


@pytest.fixture(scope="module")
def world():
    ter = AnalyticTerrain.random(3)
    p0 = pose_on(ter, 0.0, 0.0)
    lines = reference_lines(ter, p0, np.random.default_rng(3), Sensor(0.0))
    return ter, p0, ReferenceMap.from_lines(lines, RefMapConfig(smooth_points=1))


def test_height_matches_terrain(world):
    ter, p0, rm = world
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-1.2, 1.2, 500), rng.uniform(1.0, 3.0, 500)
    err = rm.height(x, y) - (ter.z(x + p0.x, y + p0.y) - p0.z)
    assert np.isfinite(err).mean() > 0.95
    assert np.nanmedian(np.abs(err)) < 0.002


def test_profiles_sorted_and_on_terrain(world):
    ter, p0, rm = world
    py, pz = rm.profiles(np.array([-0.5, 0.0, 0.7]))
    assert py.shape == (3, rm.n_lines)
    for j, x in enumerate([-0.5, 0.0, 0.7]):
        ok = np.isfinite(py[j])
        assert ok.sum() > 100
        assert np.all(np.diff(py[j][ok]) >= 0)
        assert not np.isfinite(py[j][ok.sum() :]).any()
        near = ok & (py[j] < 3.0)
        z_true = ter.z(x + p0.x, py[j][near] + p0.y) - p0.z
        assert np.median(np.abs(pz[j][near] - z_true)) < 0.003


def test_covers(world):
    _, _, rm = world
    assert rm.covers(np.array([0.0]), np.array([2.0]))[0]
    assert not rm.covers(np.array([0.0]), np.array([-3.0]))[0]
    assert not rm.covers(np.array([50.0]), np.array([2.0]))[0]


def test_gradient_matches_finite_difference(world):
    _, _, rm = world
    x, y = np.array([0.31]), np.array([1.83])
    _, gx, gy = rm.height_grad(x, y)
    h = 1e-3
    assert gy[0] == pytest.approx((rm.height(x, y + h) - rm.height(x, y - h))[0] / (2 * h), abs=0.05)
    assert gx[0] == pytest.approx((rm.height(x + h, y) - rm.height(x - h, y))[0] / (2 * h), abs=0.05)


@pytest.mark.parametrize(
    "field,value",
    [("cell_m", 0.0), ("cell_m", 1.0), ("max_gap_x_m", -1.0), ("smooth_points", 2),
     ("occlusion_gap_ratio", 0.5), ("occlusion_gap_ratio", float("nan")), ("grid_smooth_m", (0.01,)),
     ("grid_smooth_m", (-0.01, 0.0)), ("grid_smooth_m", (0.0, 1.0))],
)
def test_bad_config(field, value):
    with pytest.raises(ConfigError, match=field):
        RefMapConfig(**{field: value})


def test_empty_lines_rejected():
    with pytest.raises(ConfigError):
        ReferenceMap.from_lines([np.full((761, 3), np.nan)])


def _flat_lines(ys: np.ndarray, noise_m: float = 0.0, seed: int = 0) -> list[np.ndarray]:
    """Straight lines across X at the given Y on level ground z = 0 (optionally noisy heights)."""
    rng = np.random.default_rng(seed)
    x = np.linspace(-1.0, 1.0, 201)
    return [np.c_[x, np.full_like(x, y), rng.normal(0.0, noise_m, x.size)] for y in ys]


def test_occlusion_shadow_left_empty():
    ys = np.r_[np.arange(1.0, 1.5, 0.02), np.arange(1.62, 2.0, 0.02)]  # 12 cm unseen among 2 cm spacing
    cfg = RefMapConfig(smooth_points=1)
    masked = ReferenceMap.from_lines(_flat_lines(ys), cfg)
    bridged = ReferenceMap.from_lines(_flat_lines(ys), RefMapConfig(smooth_points=1, occlusion_gap_ratio=0))
    x, y_shadow, y_seen = np.zeros(3), np.array([1.52, 1.55, 1.60]), np.array([1.21, 1.33, 1.75])
    assert not masked.covers(x, y_shadow).any()
    assert masked.covers(x, y_seen).all()
    assert bridged.covers(x, y_shadow).all()


def test_regular_spacing_growing_with_distance_not_masked():
    ys = 1.0 + np.cumsum(np.linspace(0.02, 0.08, 40))  # spacing grows smoothly, as far lines do
    rm = ReferenceMap.from_lines(_flat_lines(ys), RefMapConfig(smooth_points=1))
    y = np.linspace(ys[0] + 0.02, ys[-1] - 0.02, 300)  # one grid cell in from either edge
    assert rm.covers(np.zeros_like(y), y).all()


def test_grid_smoothing_reduces_noise_and_keeps_coverage():
    ys = np.arange(1.0, 2.0, 0.02)
    raw = ReferenceMap.from_lines(_flat_lines(ys, 0.003), RefMapConfig(smooth_points=1, grid_smooth_m=(0, 0)))
    smooth = ReferenceMap.from_lines(_flat_lines(ys, 0.003), RefMapConfig(smooth_points=1))
    assert np.array_equal(np.isfinite(raw.grid), np.isfinite(smooth.grid))
    assert np.nanstd(smooth.grid) < 0.6 * np.nanstd(raw.grid)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_lines_shorter_than_the_smoothing_window(n):
    pts = np.c_[np.linspace(-0.1, 0.1, n), np.full(n, 1.0), np.zeros(n)]
    sm = smooth_line(pts, 9)
    assert sm.shape == pts.shape and np.allclose(sm[:, 1:], pts[:, 1:])
    rm = ReferenceMap.from_lines([pts, np.c_[np.linspace(-1, 1, 50), np.full(50, 1.1), np.zeros(50)]])
    assert rm.n_lines == (2 if n >= 2 else 1)


def _curved_lines(ys: np.ndarray, noise_m: float = 0.0, seed: int = 0, step_at_m: float | None = None):
    """Lines across X at the given Y over z = 0.2 (y - 1.5)^2 + 0.03 y (a step of 5 cm at step_at_m)."""
    rng = np.random.default_rng(seed)
    x = np.linspace(-1.0, 1.0, 201)
    out = []
    for y in ys:
        z = 0.2 * (y - 1.5) ** 2 + 0.03 * y + (0.05 if step_at_m is not None and y > step_at_m else 0.0)
        out.append(np.c_[x, np.full_like(x, y), z + rng.normal(0.0, noise_m, x.size)])
    return out


def _truth(x, y, step_at_m=None):
    return 0.2 * (y - 1.5) ** 2 + 0.03 * y + (0.05 * (y > step_at_m) if step_at_m is not None else 0.0)


def test_local_quadratic_is_exact_on_quadratic_ground_between_sparse_crossings():
    ys = np.arange(1.0, 2.0, 0.04)  # crossings 4 cm apart: linear interpolation sags between them
    cfg = dict(smooth_points=1, grid_smooth_m=(0.0, 0.0))
    fit = ReferenceMap.from_lines(_curved_lines(ys), RefMapConfig(**cfg))
    lin = ReferenceMap.from_lines(_curved_lines(ys), RefMapConfig(profile_crossings=0, **cfg))
    y = np.linspace(1.2, 1.8, 301)
    x = np.zeros_like(y)
    assert np.nanmax(np.abs(fit.height(x, y) - _truth(x, y))) < 2e-5
    assert np.nanmax(np.abs(lin.height(x, y) - _truth(x, y))) > 3e-5  # 0.2 * 0.02^2 = 8e-5 at mid-gap
    assert np.array_equal(fit.covers(x, y), lin.covers(x, y))


def test_local_quadratic_averages_the_noise_of_many_crossings():
    ys = np.arange(1.0, 2.0, 0.02)
    cfg = dict(smooth_points=1, grid_smooth_m=(0.0, 0.0))
    err = {}
    for k in (0, 8):
        lines = _curved_lines(ys, 0.003, seed=4)
        rm = ReferenceMap.from_lines(lines, RefMapConfig(profile_crossings=k, **cfg))
        gx, gy = np.meshgrid(np.linspace(-0.9, 0.9, 50), np.linspace(1.25, 1.75, 60))
        err[k] = np.nanstd(rm.height(gx, gy) - _truth(gx, gy))
    assert err[8] < 0.55 * err[0]


def test_a_step_keeps_the_linear_interpolation():
    ys = np.arange(1.0, 2.0, 0.02)
    cfg = dict(smooth_points=1, grid_smooth_m=(0.0, 0.0), occlusion_gap_ratio=0)
    fit = ReferenceMap.from_lines(_curved_lines(ys, step_at_m=1.5), RefMapConfig(**cfg))
    lin = ReferenceMap.from_lines(_curved_lines(ys, step_at_m=1.5), RefMapConfig(profile_crossings=0, **cfg))
    y = np.linspace(1.42, 1.58, 81)
    x = np.zeros_like(y)
    # a quadratic over 8 crossings each side would smear the 5 cm step over +-16 cm: the misfit test refuses
    assert np.nanmax(np.abs(fit.height(x, y) - lin.height(x, y))) < 1e-3
    far = np.linspace(1.1, 1.3, 21)
    assert np.nanmax(np.abs(fit.height(np.zeros_like(far), far) - _truth(0, far))) < 2e-5


@pytest.mark.parametrize("field,value", [("profile_crossings", 1), ("profile_crossings", 2.5),
                                         ("profile_crossings", True), ("profile_crossings", 40),
                                         ("profile_misfit_ratio", 0.5),
                                         ("profile_misfit_ratio", float("inf"))])
def test_bad_profile_fit_config(field, value):
    with pytest.raises(ConfigError, match=field):
        RefMapConfig(**{field: value})
