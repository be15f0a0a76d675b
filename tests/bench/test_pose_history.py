"""The pose history: the scalar path for small queries gives the vectorised path's answer."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bench.pose_history import BASE_FROM_ROVER_M, SMALL_QUERY, PoseHistory
from estimator.errors import ConfigError

STORED: list[tuple[float, tuple, tuple]] = []


@pytest.fixture
def history():
    h, rng = PoseHistory(50), np.random.default_rng(0)
    rot = Rotation.from_rotvec([0.1, 0.2, 0.3])
    STORED.clear()
    for i in range(40):
        rot = rot * Rotation.from_rotvec(rng.normal(0, 0.01, 3))
        STORED.append((i * 0.01, tuple(rng.normal(0, 1, 3)), tuple(rot.as_quat())))
        h.append(*STORED[-1])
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
    t, pos, quat = STORED[20]
    p, rot = history.rover_pose_at(t)
    want = Rotation.from_quat(quat).as_matrix()
    np.testing.assert_allclose(rot[0], want, atol=1e-12)
    np.testing.assert_allclose(p[0], np.array(pos) + want @ BASE_FROM_ROVER_M, atol=1e-12)


def test_between_steps_position_is_linear_and_rotation_is_scipys_slerp(history):
    from scipy.spatial.transform import Slerp

    (t0, p0, q0), (t1, p1, q1) = STORED[12], STORED[13]
    f = 0.3
    p, rot = history.rover_pose_at(t0 + f * (t1 - t0))
    want = Slerp([t0, t1], Rotation.from_quat([q0, q1]))([t0 + f * (t1 - t0)]).as_matrix()[0]
    np.testing.assert_allclose(rot[0], want, atol=1e-9)
    base = (1 - f) * np.array(p0) + f * np.array(p1)
    np.testing.assert_allclose(p[0], base + want @ BASE_FROM_ROVER_M, atol=1e-9)


def test_times_outside_the_history_are_refused(history):
    with pytest.raises(ConfigError, match="outside the stored history"):
        history.rover_pose_at(0.5)
