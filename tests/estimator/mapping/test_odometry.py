"""Wheel odometry and the dead-reckoned pose in the start-level frame."""

import math

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.mapping.odometry import Odometry, OdometryConfig, Pose, advance_pose, wheel_travel
from estimator.protocols.samples import WheelSample

CIRC = 2 * math.pi * 0.091


def test_one_revolution_is_one_circumference_and_missing_wheels_are_skipped():
    cfg = OdometryConfig()
    a = WheelSample(0.0, (0, 0, 0, 0))
    b = WheelSample(1.0, (4096, 4096, 4096, 4096))
    assert wheel_travel(a, b, cfg) == pytest.approx(CIRC)
    c = WheelSample(1.0, (4096, None, 2048, 4096))
    assert wheel_travel(a, c, cfg) == pytest.approx(CIRC * (1 + 0.5 + 1) / 3)
    assert wheel_travel(WheelSample(0.0, (None,) * 4), b, cfg) is None


def test_body_forward_follows_pitch_and_horizontal_ignores_it():
    pitch = np.deg2rad(10.0)
    cases = (("body_forward", [0, math.cos(pitch), math.sin(pitch)]), ("horizontal", [0, 1, 0]))
    for mode, expected in cases:
        odo = Odometry(OdometryConfig(mode=mode))
        for i in range(5):
            odo.update(WheelSample(i * 0.5, (i * 4096,) * 4), pitch, 0.0)
        np.testing.assert_allclose(odo.pose.position, 4 * CIRC * np.array(expected), atol=1e-12)
        assert odo.pose.travel_m == pytest.approx(4 * CIRC)


def test_yaw_is_relative_to_the_start_and_turns_left():
    odo = Odometry()
    odo.update(WheelSample(0.0, (0, 0, 0, 0)), 0.0, 1.0)
    pose = odo.update(WheelSample(1.0, (4096,) * 4), 0.0, 1.0 + math.pi / 2)
    np.testing.assert_allclose(pose.position, [-CIRC, 0.0, 0.0], atol=1e-12)
    assert pose.yaw == pytest.approx(math.pi / 2)


def test_external_travel_and_interpolated_pose():
    odo = Odometry()
    odo.add_travel(0.0, 0.0, 0.0, 0.0)
    odo.add_travel(2.0, 0.04, 0.0, 0.0)
    mid = odo.pose_at(0.5)
    np.testing.assert_allclose(mid.position, [0.0, 0.01, 0.0], atol=1e-12)
    assert odo.pose_at(-1.0).position == (0.0, 0.0, 0.0)
    assert odo.pose_at(2.5) is None
    p = advance_pose(Pose(0.0), 1.0, 1.0, 0.0, math.pi, "horizontal")
    np.testing.assert_allclose(p.position, [0.0, -1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("field", "value"), [("counts_per_rev", 0), ("wheel_radius_m", -0.1), ("mode", "fly")]
)
def test_config_validation(field, value):
    with pytest.raises(ConfigError, match=field):
        OdometryConfig(**{field: value})
    if field == "mode":
        with pytest.raises(ConfigError, match="body_forward"):
            OdometryConfig(mode=value)
