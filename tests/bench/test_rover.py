"""Rover multibody: settling on flat ground, the three-wheel build, build validation, encoders."""

import numpy as np
import pytest

from bench.rotations import attitude_from_matrix, attitude_matrix
from bench.rover.build import RoverBuild
from bench.world import World, WorldConfig
from estimator.errors import ConfigError
from estimator.protocols.samples import WheelSample


@pytest.fixture(scope="module")
def flat_world():
    with World(WorldConfig(speed_m_s=0.0)) as w:
        yield w


@pytest.fixture(scope="module")
def three_wheel_world():
    with World(WorldConfig(build=RoverBuild.three_wheel(), speed_m_s=0.0)) as w:
        yield w


def test_attitude_matrix_round_trip_and_signs():
    angles = (0.05, -0.1, 0.7)
    assert np.allclose(attitude_from_matrix(attitude_matrix(*angles)), angles)
    right_side = attitude_matrix(0.1, 0.0, 0.0) @ np.array([1.0, 0, 0])
    assert right_side[2] < 0  # positive roll: right side down
    nose = attitude_matrix(0.0, 0.1, 0.0) @ np.array([0, 1.0, 0])
    assert nose[2] > 0  # positive pitch: nose up


def test_build_validation():
    assert RoverBuild.three_wheel().wheels == ("FR", "RL", "RR")
    assert 20 <= RoverBuild().total_mass_kg <= 30
    with pytest.raises(ConfigError, match="wheels"):
        RoverBuild(wheels=("FL", "middle"))
    with pytest.raises(ConfigError, match="wheel_mass_kg"):
        RoverBuild(wheel_mass_kg=-1)


def test_flat_ground_settles_level_on_its_contacts(flat_world):
    pos, rot = flat_world.rover.world_from_rover()
    roll, pitch, yaw = np.degrees(attitude_from_matrix(rot))
    assert abs(roll) < 0.2 and abs(pitch) < 0.2 and abs(yaw) < 0.2
    assert abs(pos[2]) < 0.01
    assert np.hypot(pos[0], pos[1]) < 0.01


def test_three_wheel_leans_towards_missing_wheel(three_wheel_world):
    roll, pitch, _ = np.degrees(three_wheel_world.true_attitude_at(0.0))
    assert -5.0 < roll < -3.5
    assert -3.5 < pitch < -2.3


def test_missing_wheel_encoder_is_none(three_wheel_world):
    three_wheel_world.run_until(0.1)
    samples = [s for s in three_wheel_world.drain() if isinstance(s, WheelSample)]
    assert samples and all(s.counts[0] is None and s.counts[1] == 0 for s in samples)
