"""Known answers for the frame conventions (docs/conventions.md)."""

import numpy as np
import pytest

from estimator.geometry.frames import (
    apply,
    attitude_from_rotation,
    lerp_angle,
    level_from_rover,
    rot_x,
    rot_y,
    rot_z,
    rover_from_level,
    wrap_angle,
)

D10 = np.deg2rad(10.0)


def test_pitch_nose_up_lifts_forward_axis():
    v = level_from_rover(0.0, D10, 0.0) @ np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(v, [0.0, np.cos(D10), np.sin(D10)], atol=1e-15)


def test_roll_right_side_down():
    up = level_from_rover(D10, 0.0, 0.0) @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(up, [np.sin(D10), 0.0, np.cos(D10)], atol=1e-15)
    right = level_from_rover(D10, 0.0, 0.0) @ np.array([1.0, 0.0, 0.0])
    assert right[2] < 0  # the right side goes down


def test_yaw_turns_left():
    v = level_from_rover(0.0, 0.0, D10) @ np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(v, [-np.sin(D10), np.cos(D10), 0.0], atol=1e-15)


def test_order_roll_then_pitch_then_yaw():
    roll, pitch, yaw = np.deg2rad([20.0, 30.0, 40.0])
    R = level_from_rover(roll, pitch, yaw)
    np.testing.assert_allclose(R, rot_z(yaw) @ rot_x(pitch) @ rot_y(roll), atol=1e-15)
    other = rot_z(yaw) @ rot_y(roll) @ rot_x(pitch)  # pitch first: a different rotation
    v = np.array([1.0, 0.0, 0.0])
    assert np.linalg.norm(R @ v - other @ v) > 0.05
    # roll then pitch: the forward axis is untouched by roll, so it is lifted by exactly the pitch
    fwd = R @ np.array([0.0, 1.0, 0.0])
    assert fwd[2] == pytest.approx(np.sin(pitch), abs=1e-15)
    assert (other @ np.array([0.0, 1.0, 0.0]))[2] != pytest.approx(np.sin(pitch), abs=1e-3)


def test_rotations_are_proper():
    for f in (rot_x, rot_y, rot_z):
        R = f(0.7)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0)


def test_vectorised_matches_scalar():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-1.0, 1.0, size=(3, 5))
    Rs = level_from_rover(*angles)
    assert Rs.shape == (5, 3, 3)
    for i in range(5):
        np.testing.assert_allclose(Rs[i], level_from_rover(*angles[:, i]), atol=1e-15)
    eye = np.broadcast_to(np.eye(3), (5, 3, 3))
    np.testing.assert_allclose(rover_from_level(*angles) @ Rs, eye, atol=1e-14)


def test_attitude_round_trip():
    rng = np.random.default_rng(2)
    roll = rng.uniform(-np.pi, np.pi, 200)
    pitch = rng.uniform(-1.5, 1.5, 200)
    yaw = rng.uniform(-np.pi, np.pi, 200)
    r2, p2, y2 = attitude_from_rotation(level_from_rover(roll, pitch, yaw))
    np.testing.assert_allclose(wrap_angle(r2 - roll), 0.0, atol=1e-12)
    np.testing.assert_allclose(p2, pitch, atol=1e-12)
    np.testing.assert_allclose(wrap_angle(y2 - yaw), 0.0, atol=1e-12)
    one = attitude_from_rotation(level_from_rover(0.1, -0.2, 0.3))
    np.testing.assert_allclose(one, (0.1, -0.2, 0.3), atol=1e-15)


def test_apply_single_and_batched():
    pts = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(apply(rot_z(np.pi / 2), pts), [[-1, 0, 0], [0, 1, 0]], atol=1e-15)
    Rs = rot_z(np.array([np.pi / 2, np.pi]))
    np.testing.assert_allclose(apply(Rs, pts), [[-1, 0, 0], [-1, 0, 0]], atol=1e-15)


def test_angle_helpers_handle_wrap():
    assert wrap_angle(np.pi + 0.1) == pytest.approx(-np.pi + 0.1)
    assert lerp_angle(np.pi - 0.1, -np.pi + 0.1, 0.5) == pytest.approx(-np.pi)
