"""The dense matcher's optional weights by the range noise projected on the residual (``noise_weights``)."""

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.slip.matchers.dense import DenseConfig
from estimator.slip.matchers.dense_fit import _point_weights, point_rays
from estimator.slip.matching import get_matcher
from scenarios.runners.synthetic_lines import matched_lines


def test_weights_average_one_on_the_map_and_grow_where_the_ray_meets_the_ground_square():
    pts_t = np.array([[0.0, 0.0, 0.0], [1.0, 1.5, 3.0], [0.0, 0.0, 0.0]])  # near (steep ray) to far
    rays = point_rays(pts_t, DenseConfig(noise_weights=True))
    on = np.ones((1, 3), dtype=bool)
    flat = np.zeros((1, 3))
    w = _point_weights(rays, flat, flat, on)
    assert w.mean() == pytest.approx(1.0)
    assert w[0, 0] < w[0, 1] < w[0, 2]  # the far point's ray meets the ground most obliquely
    off = np.array([[True, False, True]])
    w_off = _point_weights(rays, flat, flat, off)
    assert w_off[0, 1] == 0 and w_off.sum() == pytest.approx(2.0)
    assert point_rays(pts_t, DenseConfig()) is None


def test_range_growth_weighs_far_points_down():
    pts_t = np.array([[0.0, 0.0], [1.0, 8.0], [0.0, 0.0]])
    on, flat = np.ones((1, 2), dtype=bool), np.zeros((1, 2))
    same = _point_weights(point_rays(pts_t, DenseConfig(noise_weights=True)), flat, flat, on)
    grows = _point_weights(point_rays(pts_t, DenseConfig(noise_weights=True, range_noise_per_m=0.002)),
                           flat, flat, on)
    assert grows[0, 1] / grows[0, 0] < same[0, 1] / same[0, 0]


def test_weighted_matcher_finds_the_travel_of_seeded_lines():
    rm, lines = matched_lines(331, 31, 12, 0.002, 0.003, 1.0, 0.1)
    m = get_matcher("dense", DenseConfig(noise_weights=True))
    err = [1e3 * (e.y_m - y) for line, prior, y in lines if (e := m.match(line, rm, prior)).valid]
    assert len(err) >= 8
    assert np.sqrt(np.mean(np.square(err))) < 10.0


def test_range_noise_must_be_positive():
    with pytest.raises(ConfigError):
        DenseConfig(range_noise_m=0.0)
    with pytest.raises(ConfigError):
        DenseConfig(noise_weights=1)
