"""The direct-speed paths of the bench against the exact ones they replace (issue 22).

The LRF takes its rays' poses from ``rover_frames_at`` (the steps' frames interpolated linearly, one
matrix product a line) instead of slerping 761 poses; the attitude sensor and the truth ticks take
their angles in floats; the truth log records scalars without asking numpy their shape. The third
round's float paths (one pose, one quaternion's matrix, the attitude error) give numpy's values bit for bit.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bench.draws import STREAM_ATTITUDE_NOISE, keyed_rng
from bench.pose_history import PoseHistory, frames_of
from bench.rotations import attitude_from_matrix, attitude_one, matrix_from_quat, matrix_one
from bench.rover.build import BASE_FROM_ROVER_M
from bench.rover.tilt_motor import TiltMotor, TiltMotorConfig
from bench.sensors.attitude import AttitudeErrorModel, AttitudeErrorModelConfig
from bench.sensors.lrf import LrfModel, LrfModelConfig
from bench.sensors.lrf_geometry import beams_rover, beams_world, frames_from_poses, pan_angles_rad
from bench.terrain.heightfield import terrain_kinds
from bench.truth import TruthLog
from bench.world import World, WorldConfig
from estimator.errors import ConfigError


@pytest.fixture(scope="module")
def rocking_world():
    """An undulating terrain driven for 3 s: the chassis pitches, rolls and jitters on its contacts."""
    with World(WorldConfig(terrain_kind="undulating", terrain_seed=4)) as w:
        w.run_until(3.0)
        yield w


def _history(step_rad: float, steps: int = 60) -> PoseHistory:
    h, rng = PoseHistory(steps + 5), np.random.default_rng(7)
    rot = Rotation.from_rotvec([0.2, -0.1, 0.4])
    for i in range(steps):
        rot = rot * Rotation.from_rotvec(rng.normal(0, step_rad, 3))
        pos = rng.normal(0, 0.01, 3) + np.array([0.0, i * 1e-4, 0.0])
        h.append(i / 240, tuple(pos), tuple(rot.as_quat()))
    return h


def _frames_exact(h: PoseHistory, t: np.ndarray) -> np.ndarray:
    return frames_from_poses(*h.rover_pose_at(t))


@pytest.mark.parametrize("step_rad, tol", [(1e-4, 1e-8), (1e-3, 1e-6)])
def test_frames_are_the_slerped_poses_to_second_order_in_a_steps_rotation(step_rad, tol):
    h = _history(step_rad)
    t = 0.05 + np.arange(761) * 0.05 / 1440
    got = h.rover_frames_at(t)
    assert got.shape == (761, 12)
    np.testing.assert_allclose(got, _frames_exact(h, t), rtol=0, atol=tol)
    assert np.abs(got - _frames_exact(h, t)).max() > 0  # a linear interpolation, not the slerp itself


def test_frames_at_the_stored_steps_are_exact_and_out_of_range_is_refused():
    h = _history(1e-3)
    t = np.array([10 / 240, 11 / 240, 30 / 240, 31 / 240, 32 / 240])
    np.testing.assert_allclose(h.rover_frames_at(t), _frames_exact(h, t), rtol=0, atol=1e-15)
    with pytest.raises(ConfigError, match="rover_frames_at"):
        h.rover_frames_at(np.array([0.1, 1.0]))


def test_frames_of_is_origin_then_the_rotations_columns():
    rng = np.random.default_rng(1)
    quat = Rotation.from_rotvec(rng.normal(0, 1, (20, 3))).as_quat()
    pos = rng.normal(0, 1, (20, 3))
    rot = matrix_from_quat(quat)
    want = frames_from_poses(pos + rot @ BASE_FROM_ROVER_M, rot)
    np.testing.assert_allclose(frames_of(pos, quat), want, rtol=0, atol=1e-14)


def test_the_worlds_frames_follow_its_poses_on_a_rocking_rover(rocking_world):
    w = rocking_world
    t = w.clock.t_s - 0.2 + np.arange(761) * 0.05 / 1440
    want = frames_from_poses(*w.rover_pose_at(t))
    np.testing.assert_allclose(w.rover_frames_at(t), want, rtol=0, atol=1e-7)


class _PosesOnly:
    """The world as a stand-in sees it: poses, no frames."""

    def __init__(self, world: World) -> None:
        self.world, self.client_id, self.truth = world, world.client_id, world.truth

    def rover_pose_at(self, t_s):
        return self.world.rover_pose_at(t_s)


def test_line_rays_from_frames_match_the_slerped_beams_within_a_micrometre(rocking_world):
    w = rocking_world
    lrf = LrfModel(LrfModelConfig(), TiltMotor())
    t_line = w.clock.t_s - 0.3
    fast, slow = lrf.line_rays(w, t_line), lrf.line_rays(_PosesOnly(w), t_line)
    cfg = lrf.config
    pos, rot = w.rover_pose_at(slow.t_steps_s)
    origin_r, u_r = beams_rover(np.deg2rad(slow.tilt_deg), pan_angles_rad(cfg.steps, cfg.first_step_deg,
                                                                          cfg.step_deg),
                                cfg.mount_height_m, cfg.l_gap_m)
    origin, u = beams_world(pos, rot, origin_r, u_r)
    np.testing.assert_allclose(slow.origin, origin, rtol=0, atol=1e-12)
    np.testing.assert_allclose(slow.direction, u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.origin, origin, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.direction, u, rtol=0, atol=1e-7)  # 3 um at 30 m


def test_attitude_one_is_attitude_from_matrix():
    rng = np.random.default_rng(2)
    for rot in Rotation.from_rotvec(rng.normal(0, 1.5, (200, 3))).as_matrix():
        want = [float(a) for a in attitude_from_matrix(rot)]
        assert list(attitude_one(rot.tolist())) == pytest.approx(want, abs=1e-15)


def test_truth_records_scalars_as_given_and_copies_arrays():
    log = TruthLog()
    arr = np.array([1.0, 2.0])
    log.record("c", 0.0, a=1.5, b=np.float64(2.5), n=3, v=arr)
    arr[0] = 9.0
    ch = log.channel("c")
    assert ch["a"].tolist() == [1.5] and ch["b"].tolist() == [2.5] and ch["n"].tolist() == [3]
    assert ch["v"].tolist() == [[1.0, 2.0]]


@pytest.mark.parametrize("kind", terrain_kinds())
def test_hits_of_the_frames_rays_are_within_a_millimetre_of_the_slerped_rays_on_every_terrain(kind):
    with World(WorldConfig(terrain_kind=kind, terrain_seed=3)) as w:
        w.run_until(1.2)
        for tilt_deg in (25.0, 45.0, 65.0):
            lrf = LrfModel(LrfModelConfig(), TiltMotor(TiltMotorConfig(initial_deg=tilt_deg)))
            t_line = w.clock.t_s - 0.3
            _, fast = lrf.measure(w, lrf.line_rays(w, t_line))
            _, slow = lrf.measure(w, lrf.line_rays(_PosesOnly(w), t_line))
            hit = np.isfinite(slow["range_true_m"])
            assert hit.sum() > 100, tilt_deg  # the line sees the ground
            np.testing.assert_array_equal(fast["body_ids"], slow["body_ids"])
            for key in ("range_true_m", "hit_points_world"):  # the bound is 1 mm; measured about 1 nm
                np.testing.assert_allclose(fast[key][hit], slow[key][hit], rtol=0, atol=1e-5, err_msg=key)


def test_pose_one_is_rover_pose_at_bit_for_bit_and_refuses_times_outside():
    h = _history(1e-3)
    for t in (0.0, 7.3 / 240, 59 / 240):
        pos, rot = h.rover_pose_at(np.array([t, t]))  # the array path
        one_pos, one_rot = h.pose_one(t)
        assert one_pos == pos[0].tolist() and one_rot == rot[0].tolist()
    with pytest.raises(ConfigError, match="rover_pose_at"):
        h.pose_one(1.0)


def test_matrix_one_is_matrix_from_quat_bit_for_bit():
    rng = np.random.default_rng(3)
    for _ in range(500):
        q = rng.normal(size=4)
        q = q / np.linalg.norm(q) * (1 + rng.normal(0, 1e-8))
        np.testing.assert_array_equal(matrix_one(tuple(q.tolist())), matrix_from_quat(q))


@pytest.mark.parametrize("per_line_s, noise", [(None, 0.0), (0.05, 0.2)])
def test_the_attitude_errors_floats_are_its_arrays(per_line_s, noise):
    cfg = AttitudeErrorModelConfig(mode="uniform", bound_deg=1.0, axes="all", bias_pitch_deg=0.3,
                                   noise_sigma_deg=noise, per_line_s=per_line_s, seed=5)
    floats, arrays = AttitudeErrorModel(cfg, 0.1), AttitudeErrorModel(cfg, 0.1)
    for t in 0.1 + 0.02 * np.arange(30):
        expected = np.deg2rad(_random_deg(arrays, t) * cfg.axes_mask) + cfg.bias_rad
        assert floats.error_one(float(t)) == expected.tolist()


def _random_deg(model: AttitudeErrorModel, t: float) -> np.ndarray:
    """The error model's draw in degrees as the array code built it (zeros + uniform + noise)."""
    cfg = model.config
    out = np.zeros(3) + np.array(model._uniform(t))
    if cfg.noise_sigma_deg > 0:
        rng = keyed_rng(cfg.seed, STREAM_ATTITUDE_NOISE, model.tick(t))
        out = out + rng.normal(0.0, cfg.noise_sigma_deg, 3)
    return out
