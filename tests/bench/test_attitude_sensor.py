"""Attitude sensor: angle extraction, truth passthrough, Table 3's uniform error, bias, noise, seeds."""

from __future__ import annotations

import numpy as np
import pytest

from bench.rotations import attitude_matrix, euler_from_matrix
from bench.sensors.attitude import (
    AttitudeErrorModel,
    AttitudeErrorModelConfig,
    AttitudeSensorConfig,
    AttitudeSensorModel,
)
from estimator.errors import ConfigError
from tests.bench.sensor_standin import StandInTruth, scripted_pose


class PoseOnlyWorld:
    """Scripted pose and a truth recorder (no physics needed by the attitude sensor)."""

    def __init__(self, angles=None) -> None:
        self.truth = StandInTruth()
        self._pose = scripted_pose(angles=angles)

    def rover_pose_at(self, t_s):
        return self._pose(t_s)


def wobble(t):
    """Roll, pitch, yaw in rad, varying in time."""
    return 0.05 * np.sin(2 * t), 0.08 * np.cos(1.3 * t), 0.3 + 0.1 * t


def sample_many(error: AttitudeErrorModelConfig, duration_s: float = 100.0, angles=wobble,
                chunk_s: float = 0.5):
    world = PoseOnlyWorld(angles)
    sensor = AttitudeSensorModel(AttitudeSensorConfig(error=error))
    samples = []
    for k in range(round(duration_s / chunk_s)):
        samples += sensor.update(world, k * chunk_s, (k + 1) * chunk_s)
    t = np.array([s.t_s for s in samples])
    measured = np.array([[s.roll_rad, s.pitch_rad, s.yaw_rad] for s in samples])
    true = np.stack(np.broadcast_arrays(*wobble(t)), axis=1) if angles is wobble else None
    if true is not None:  # the sensor reports yaw in [-pi, pi]: unwrap it to compare with the script
        measured[:, 2] = true[:, 2] + (measured[:, 2] - true[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return t, measured, true, world


def test_extraction_inverts_the_convention_and_signs_match_the_conventions():
    rng = np.random.default_rng(3)
    for roll, pitch, yaw in rng.uniform([-1.5, -1.5, -3.1], [1.5, 1.5, 3.1], (50, 3)):
        np.testing.assert_allclose(euler_from_matrix(attitude_matrix(roll, pitch, yaw)), [roll, pitch, yaw],
                                   atol=1e-12)
    nose_up = attitude_matrix(0.0, np.deg2rad(10), 0.0) @ [0, 1, 0]
    right_down = attitude_matrix(np.deg2rad(10), 0.0, 0.0) @ [1, 0, 0]
    turn_left = attitude_matrix(0.0, 0.0, np.deg2rad(10)) @ [0, 1, 0]
    assert nose_up[2] > 0.17 and right_down[2] < -0.17 and turn_left[0] < -0.17


def test_mode_none_returns_the_truth_at_50_hz():
    t, measured, true, world = sample_many(AttitudeErrorModelConfig(), duration_s=2.0, chunk_s=1 / 240)
    assert len(t) == 101
    np.testing.assert_allclose(t, 0.02 * np.arange(101), atol=1e-12)
    np.testing.assert_allclose(measured, true, atol=1e-12)
    recs = world.truth.records["attitude"]
    assert all(r["measured_pitch_rad"] == r["pitch_rad"] and r["measured_roll_rad"] == r["roll_rad"]
               and r["measured_yaw_rad"] == r["yaw_rad"] for r in recs)


def test_rates_are_the_derivatives_of_the_angles():
    world = PoseOnlyWorld(wobble)
    sensor = AttitudeSensorModel()
    samples = sensor.update(world, 0.0, 1.0)
    s = samples[25]
    assert s.t_s == pytest.approx(0.5)
    expected = [0.1 * np.cos(1.0), -0.104 * np.sin(0.65), 0.1]
    np.testing.assert_allclose([s.roll_rate, s.pitch_rate, s.yaw_rate], expected, atol=2e-3)
    assert samples[0].yaw_rate == 0.0  # no history before the start


@pytest.mark.parametrize("bound_deg", [1.0, 3.0])
def test_uniform_error_is_bounded_with_mean_abs_half_the_bound(bound_deg):
    error = AttitudeErrorModelConfig(mode="uniform", bound_deg=bound_deg, axes="both", seed=7)
    _, measured, true, _ = sample_many(error)
    err_deg = np.rad2deg(measured - true)
    assert len(err_deg) == 5001
    assert np.abs(err_deg[:, :2]).max() <= bound_deg
    np.testing.assert_allclose(np.abs(err_deg[:, :2]).mean(axis=0), bound_deg / 2, rtol=0.04)
    np.testing.assert_allclose(err_deg[:, 2], 0.0, atol=1e-9)
    assert abs(np.corrcoef(err_deg[:, 0], err_deg[:, 1])[0, 1]) < 0.05


@pytest.mark.parametrize(("axes", "active"), [("pitch", [False, True]), ("roll", [True, False])])
def test_uniform_error_on_one_axis_only(axes, active):
    _, measured, true, _ = sample_many(AttitudeErrorModelConfig(mode="uniform", bound_deg=2.0, axes=axes),
                                       duration_s=10.0)
    spread = np.rad2deg(measured - true)[:, :2].std(axis=0)
    assert np.array_equal(spread > 0.5, active)
    assert np.all(spread[~np.array(active)] < 1e-9)


def test_same_seed_same_draws_other_seed_other_draws():
    def draws(seed):
        error = AttitudeErrorModelConfig(mode="uniform", bound_deg=1.0, seed=seed)
        return sample_many(error, duration_s=5.0)[1]

    assert np.array_equal(draws(4), draws(4))
    assert not np.allclose(draws(4), draws(5))


def test_bias_shows_up_as_bias():
    error = AttitudeErrorModelConfig(bias_roll_deg=-0.3, bias_pitch_deg=0.5, bias_yaw_deg=1.0)
    _, measured, true, _ = sample_many(error, duration_s=5.0)
    np.testing.assert_allclose(np.rad2deg(measured - true), np.broadcast_to([-0.3, 0.5, 1.0], true.shape),
                               atol=1e-9)


def test_gaussian_noise_has_the_configured_sigma():
    _, measured, true, world = sample_many(AttitudeErrorModelConfig(noise_sigma_deg=0.2, axes="all", seed=1))
    yaw = np.array([r["measured_yaw_rad"] for r in world.truth.records["attitude"]])
    assert np.all(np.abs(yaw) <= np.pi) and true[-1, 2] > 10.0  # reported yaw is wrapped
    err = np.rad2deg(measured - true)
    np.testing.assert_allclose(err.std(axis=0), 0.2, rtol=0.05)
    assert np.all(np.abs(err.mean(axis=0)) < 0.01)


def test_per_line_hold_keeps_one_draw_per_period():
    error = AttitudeErrorModelConfig(mode="uniform", bound_deg=1.0, per_line_s=0.1, seed=2)
    t, measured, true, _ = sample_many(error, duration_s=2.0)
    err = measured - true
    period = np.floor(t / 0.1 + 1e-9).astype(int)
    for k in range(20):
        block = err[period == k]
        assert len(block) == 5 and np.allclose(block, block[0], atol=1e-12)
    assert len(np.unique(np.round(err[:, 1], 12))) == 21


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"mode": "gauss"}, "mode"), ({"axes": "yaw"}, "axes"), ({"mode": "uniform"}, "bound_deg"),
     ({"bound_deg": 1.0}, "bound_deg"), ({"noise_sigma_deg": -1.0}, "noise_sigma_deg"),
     ({"per_line_s": 0.0}, "per_line_s"), ({"bias_pitch_deg": float("nan")}, "bias_pitch_deg")],
)
def test_bad_error_config_is_refused(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        AttitudeErrorModelConfig(**kwargs)


def test_unknown_mode_lists_the_valid_ones():
    with pytest.raises(ConfigError, match=r"mode: 'gauss' is not a valid choice; allowed: 'none', 'uniform'"):
        AttitudeErrorModelConfig(mode="gauss")


def test_attitude_errors_are_a_function_of_the_sample_time_not_of_the_calls():
    cfg = AttitudeErrorModelConfig(mode="uniform", bound_deg=1.0, noise_sigma_deg=0.1, seed=3)
    times = 0.02 * np.arange(40)
    forward = [AttitudeErrorModel(cfg).error_rad(t) for t in times]
    model = AttitudeErrorModel(cfg)
    backward = [model.error_rad(t) for t in times[::-1]][::-1]
    np.testing.assert_array_equal(forward, backward)
    again = AttitudeErrorModel(cfg)
    for t in times[:5]:
        again.error_rad(t)
    np.testing.assert_array_equal(again.error_rad(times[20]), forward[20])  # asked twice, same draw
    np.testing.assert_array_equal(again.error_rad(times[20] + 0.004), forward[20])  # its tick's draw
    assert not np.array_equal(forward[20], forward[21])


def test_a_per_line_error_counts_its_slots_from_the_origin_line():
    cfg = AttitudeErrorModelConfig(mode="uniform", bound_deg=1.0, per_line_s=0.05, seed=4)
    direct = AttitudeErrorModel(cfg, 0.0)
    hil = AttitudeErrorModel(cfg, 3.2)  # a HIL run's origin line at 3.2 s of device time
    for k in range(6):
        for within in (0.0, 0.013, 0.049):
            np.testing.assert_array_equal(hil.error_rad(3.2 + 0.05 * k + within),
                                          direct.error_rad(0.05 * k + within))
    assert not np.array_equal(direct.error_rad(0.0), direct.error_rad(0.05))
