"""LRF model: geometry against a flat floor, time of each step, line timing, range codes, noise."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from bench.rover.tilt_motor import TiltMotor, TiltMotorConfig, sweep_plan
from bench.sensors.lrf import LRF_TOO_NEAR_MM, LrfModel, LrfModelConfig, encode_ranges
from estimator.errors import ConfigError
from estimator.protocols.samples import LRF_DMIN_MM, LRF_NO_ECHO_MM
from tests.bench.sensor_standin import StandInWorld, scripted_pose

H, L_GAP = 1.48, 0.1015
STEP_S = 0.05 / 1440


def floor_ranges(tilt_deg: np.ndarray, c_z: np.ndarray, max_range_m: float = 30.0) -> np.ndarray:
    """Analytic range to z = 0 of each step, derived here: r = -c_z / u_z, NaN if not downward or too far."""
    psi = np.deg2rad((np.arange(761) - 380) * 0.25)
    u_z = -np.cos(psi) * np.cos(np.deg2rad(tilt_deg))
    with np.errstate(divide="ignore"):
        r = np.where(u_z < 0, -c_z / u_z, np.nan)
    return np.where(r <= max_range_m, r, np.nan)


@pytest.fixture
def level_world():
    world = StandInWorld(scripted_pose())
    yield world
    world.close()


def motor_at(angle_deg: float) -> TiltMotor:
    return TiltMotor(TiltMotorConfig(initial_deg=angle_deg))


def test_centre_step_at_45_deg_reads_the_conventions_range(level_world):
    lrf = LrfModel(LrfModelConfig(), motor_at(45.0))
    (line,) = level_world.run([lrf], 0.05)[0]
    assert line.ranges_mm.dtype == np.int32 and line.ranges_mm.shape == (761,)
    assert abs(line.ranges_mm[380] - (H * np.sqrt(2) - L_GAP) * 1000) <= 1.0


def test_every_step_matches_the_analytic_floor_range(level_world):
    lrf = LrfModel(LrfModelConfig(), motor_at(45.0))
    (line,) = level_world.run([lrf], 0.05)[0]
    c_z = H - L_GAP * np.cos(np.deg2rad(45.0))
    expected = floor_ranges(np.full(761, 45.0), c_z)
    hit = np.isfinite(expected)
    assert 600 < hit.sum() < 761
    np.testing.assert_allclose(line.ranges_mm[hit], expected[hit] * 1000, atol=1.0)
    assert np.all(line.ranges_mm[~hit] == LRF_NO_ECHO_MM)
    assert line.ranges_mm[0] == LRF_NO_ECHO_MM and line.ranges_mm[760] == LRF_NO_ECHO_MM
    truth = level_world.truth.records["lrf"][0]
    np.testing.assert_allclose(truth["hit_points_world"][hit, 2], 0.0, atol=1e-9)
    assert np.all(np.isnan(truth["hit_points_world"][~hit]))
    assert np.all(truth["body_ids"][hit] == level_world.floor_id)
    np.testing.assert_allclose(truth["range_true_m"][hit], expected[hit], rtol=1e-9)


def test_left_steps_look_left():
    world = StandInWorld(scripted_pose())
    try:
        lrf = LrfModel(LrfModelConfig(), motor_at(45.0))
        world.run([lrf], 0.05)
        points = world.truth.records["lrf"][0]["hit_points_world"]
        assert points[700, 0] < -1.0 and points[60, 0] > 1.0
        np.testing.assert_allclose(points[380, :2], [0.0, H], atol=1e-9)
    finally:
        world.close()


def test_each_step_is_measured_from_the_pose_at_its_own_time():
    speed = 2.0  # m/s upward: 0.1 m within one rotation, so the time of step 760 shows clearly
    world = StandInWorld(scripted_pose(velocity=(0.0, 0.0, speed)))
    try:
        lrf = LrfModel(LrfModelConfig(), motor_at(45.0))
        lines = world.run([lrf], 0.05 * 3)[0]
        line = lines[2]
        t_steps = line.t_s + STEP_S * np.arange(761)
        c_z = H - L_GAP * np.cos(np.deg2rad(45.0)) + speed * t_steps
        expected = floor_ranges(np.full(761, 45.0), c_z)
        at_line_start = floor_ranges(np.full(761, 45.0), c_z[0] + 0 * t_steps)
        np.testing.assert_allclose(line.ranges_mm[380], expected[380] * 1000, atol=1.0)
        np.testing.assert_allclose(line.ranges_mm[700], expected[700] * 1000, atol=1.0)
        assert line.ranges_mm[700] - at_line_start[700] * 1000 > 50.0
    finally:
        world.close()


def test_tilt_is_taken_at_each_step_time(level_world):
    motor = motor_at(90.0)
    motor.run_plan(sweep_plan(90.0, 20.0))
    lrf = LrfModel(LrfModelConfig(), motor)
    level_world.run([lrf], 0.5)
    tilt = level_world.truth.records["lrf"][3]["tilt_deg"]
    np.testing.assert_allclose(tilt[760] - tilt[0], -7.0 * 760 * STEP_S, atol=1e-9)
    np.testing.assert_allclose(tilt[0], 90.0 - 7.0 * 0.15, atol=1e-9)


def test_sweep_90_to_20_gives_200_lines_035_deg_apart(level_world):
    motor = motor_at(90.0)
    motor.run_plan(sweep_plan(90.0, 20.0, 7.0))
    lrf = LrfModel(LrfModelConfig(), motor)
    lines = level_world.run([lrf], 10.0)[0]
    assert len(lines) == 200
    assert motor.idle and motor.angle_deg == 20.0
    assert motor.tilt_at(10.0 - 1e-3) > 20.0
    mean_tilt = np.array([rec["tilt_deg"].mean() for rec in level_world.truth.records["lrf"]])
    np.testing.assert_allclose(np.diff(mean_tilt), -0.35, atol=1e-9)
    np.testing.assert_allclose(mean_tilt[0], 90.0 - 7.0 * 380 * STEP_S, atol=1e-9)


def test_line_times_are_exact_multiples_from_the_start_no_repeat_no_gap(level_world):
    lrf = LrfModel(LrfModelConfig(), motor_at(60.0))
    t0 = 0.3
    lines = level_world.run([lrf], 1.0, t0_s=t0)[0]
    times = np.array([line.t_s for line in lines])
    assert len(lines) == 20  # line 19 ends at t0 + 0.95 + 0.0499653 <= t0 + 1.0; line 20 is not due yet
    np.testing.assert_allclose(times, t0 + 0.05 * np.arange(len(lines)), atol=1e-12)
    more = level_world.run([lrf], 0.1, t0_s=t0 + 1.0)[0]
    np.testing.assert_allclose([m.t_s for m in more], t0 + 0.05 * np.array([20, 21]), atol=1e-12)


def test_too_near_reads_an_error_code_below_dmin():
    world = StandInWorld(scripted_pose(start=(0.0, 0.0, -(H - 0.11))))
    try:
        lrf = LrfModel(LrfModelConfig(), motor_at(45.0))
        (line,) = world.run([lrf], 0.05)[0]
        assert line.ranges_mm[380] == LRF_TOO_NEAR_MM < LRF_DMIN_MM
        assert line.ranges_mm[380] != LRF_NO_ECHO_MM
    finally:
        world.close()


def test_encode_ranges_codes():
    ranges = np.array([np.nan, 0.05, 0.0996, 0.1004, 1.23449, 29.9996, 30.2])
    out = encode_ranges(ranges, min_range_mm=100, max_range_m=30.0)
    assert out.tolist() == [LRF_NO_ECHO_MM, LRF_TOO_NEAR_MM, 100, 100, 1234, 30000, LRF_NO_ECHO_MM]


def test_range_noise_is_seeded_and_has_the_configured_sigma(level_world):
    def run(seed):
        lrf = LrfModel(LrfModelConfig(range_noise_mm=5.0, seed=seed), motor_at(45.0))
        return np.concatenate([line.ranges_mm for line in level_world.run([lrf], 0.2)[0]])

    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    truth = np.concatenate([rec["range_true_m"] for rec in level_world.truth.records["lrf"][:4]])
    hit = np.isfinite(truth)
    error_mm = a[hit] - truth[hit] * 1000
    assert abs(error_mm.std() - 5.0) < 0.4 and abs(error_mm.mean()) < 0.5


@pytest.mark.parametrize(
    ("field", "value"),
    [("steps", 0), ("step_deg", -0.25), ("rotation_s", 0.0), ("max_range_m", float("nan")),
     ("range_noise_mm", -1.0), ("min_range_mm", 1.5), ("l_gap_m", -0.1), ("steps", 2000)],
)
def test_bad_config_is_refused_naming_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        LrfModelConfig(**{field: value})


def test_collision_filter_mask_lets_rays_pass_bodies_outside_the_mask(level_world):
    cid = level_world.client_id
    box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.2, 0.2, 0.2], physicsClientId=cid)
    body = p.createMultiBody(0, box, basePosition=[0.0, 1.0, 0.6], physicsClientId=cid)
    p.setCollisionFilterGroupMask(body, -1, 2, 0xFFFF, physicsClientId=cid)
    p.setCollisionFilterGroupMask(level_world.floor_id, -1, 1, 0xFFFF, physicsClientId=cid)
    seen = {}
    for mask in (-1, 1):
        lrf = LrfModel(LrfModelConfig(collision_filter_mask=mask), motor_at(45.0))
        level_world.run([lrf], 0.05)
        seen[mask] = level_world.truth.records["lrf"][-1]["body_ids"][380]
    assert seen == {-1: body, 1: level_world.floor_id}
