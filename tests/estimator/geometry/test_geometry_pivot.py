"""level_points with a pivot: the rotation turns points about the given rover-frame point."""

import numpy as np
import pytest

from estimator.geometry.compensation import level_points

LRF_AXIS = np.array([0.0, 0.0, 1.48])


def test_default_pivot_is_the_origin():
    pts = np.array([[0.3, 2.0, -0.1], [-1.0, 1.5, 0.2]])
    plain = level_points(pts, 0.02, -0.03, 0.1)
    assert np.allclose(level_points(pts, 0.02, -0.03, 0.1, pivot=np.zeros(3)), plain)


def test_pitch_90_deg_about_the_tilt_axis():
    # Rx(90 deg) maps (0, y, z) to (0, -z, y); about c = (0, 0, 1.48): p - c = (0, 1, -1.48)
    # -> (0, 1.48, 1) -> + c = (0, 1.48, 2.48).
    out = level_points(np.array([[0.0, 1.0, 0.0]]), 0.0, np.pi / 2, pivot=LRF_AXIS)
    assert out[0] == pytest.approx([0.0, 1.48, 2.48], abs=1e-12)


def test_roll_leaves_points_on_the_pivot_axis_alone():
    # A roll error turns about the Y axis through the pivot: a point straight ahead of the LRF
    # (X = 0, Z = 1.48) does not move; the same point turned about the ground origin does.
    ahead = np.array([[0.0, 3.0, 1.48]])
    assert np.allclose(level_points(ahead, 0.05, 0.0, pivot=LRF_AXIS), ahead)
    moved = level_points(ahead, 0.05, 0.0)
    assert np.linalg.norm(moved - ahead) == pytest.approx(1.48 * 2 * np.sin(0.025), rel=1e-9)


def test_pivot_of_wrong_size_is_refused():
    with pytest.raises(ValueError):
        level_points(np.zeros((1, 3)), 0.0, 0.0, pivot=np.zeros(2))
