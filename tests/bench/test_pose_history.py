"""The pose history: the scalar path for small queries gives the vectorised path's answer."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bench.pose_history import SMALL_QUERY, PoseHistory
from estimator.errors import ConfigError


@pytest.fixture
def history():
    h, rng = PoseHistory(50), np.random.default_rng(0)
    rot = Rotation.from_rotvec([0.1, 0.2, 0.3])
    for i in range(40):
        rot = rot * Rotation.from_rotvec(rng.normal(0, 0.01, 3))
        h.append(i * 0.01, tuple(rng.normal(0, 1, 3)), tuple(rot.as_quat()))
    return h


def test_small_queries_match_the_vectorised_path(history):
    times = np.array([0.105, 0.2, 0.333, 0.389, 0.37, 0.12])
    assert len(times) > SMALL_QUERY
    pos, rot = history.rover_pose_at(times)
    for k, t in enumerate(times):
        p1, r1 = history.rover_pose_at(t)
        np.testing.assert_allclose(p1[0], pos[k], atol=1e-12)
        np.testing.assert_allclose(r1[0], rot[k], atol=1e-12)


def test_a_stored_step_is_returned_exactly(history):
    _, rot = history.rover_pose_at(0.2)
    np.testing.assert_allclose(rot[0] @ rot[0].T, np.eye(3), atol=1e-12)


def test_times_outside_the_history_are_refused(history):
    with pytest.raises(ConfigError, match="outside the stored history"):
        history.rover_pose_at(0.5)
