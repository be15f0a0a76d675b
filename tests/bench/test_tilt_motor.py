"""Tilt motor: rate limit, range, plans, exact interpolation of the history, 50 Hz samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.rover.tilt_motor import Hold, MoveTo, TiltMotor, TiltMotorConfig, hold_plan, sweep_plan
from estimator.errors import ConfigError
from estimator.protocols.samples import TiltSample

DT = 1.0 / 240.0


def drive(motor: TiltMotor, duration_s: float, t0_s: float = 0.0) -> list[TiltSample]:
    samples = []
    for k in range(round(duration_s / DT)):
        samples += motor.update(None, t0_s + k * DT, t0_s + (k + 1) * DT)
    return samples


def test_command_is_rate_limited_to_7_deg_s():
    motor = TiltMotor()
    motor.command(20.0)
    drive(motor, 1.0)
    assert motor.angle_deg == pytest.approx(83.0, abs=1e-9)
    assert motor.tilt_at(0.5) == pytest.approx(86.5, abs=1e-9)


def test_slower_rate_and_reaching_the_target_between_physics_steps():
    motor = TiltMotor()
    motor.command(89.9, rate_deg_s=3.5)  # reached at 0.1 / 3.5 = 28.57 ms, between two steps
    drive(motor, 0.1)
    assert motor.angle_deg == 89.9
    assert motor.tilt_at(0.01) == pytest.approx(90.0 - 0.035, abs=1e-9)
    assert motor.tilt_at(0.1 / 3.5) == pytest.approx(89.9, abs=1e-9)
    assert motor.tilt_at(0.05) == pytest.approx(89.9, abs=1e-12)


@pytest.mark.parametrize("target", [19.9, 90.1, float("nan")])
def test_out_of_range_target_is_refused(target):
    with pytest.raises(ConfigError, match="target_deg"):
        TiltMotor().command(target)


def test_rate_above_the_limit_is_refused():
    with pytest.raises(ConfigError, match="rate_deg_s"):
        TiltMotor().command(40.0, rate_deg_s=8.0)
    with pytest.raises(ConfigError, match="target_deg"):
        TiltMotor().run_plan([MoveTo(50.0), MoveTo(10.0)])


def test_sweep_90_to_20_takes_10_s():
    motor = TiltMotor()
    motor.run_plan(sweep_plan(90.0, 20.0, 7.0))
    drive(motor, 9.9)
    assert not motor.idle
    drive(motor, 0.1, t0_s=9.9)
    assert motor.idle and motor.angle_deg == 20.0
    times = np.array([9.0, 9.5, 9.99, 10.0])
    np.testing.assert_allclose(motor.tilt_at(times), 90.0 - 7.0 * times, atol=1e-9)


def test_sweep_first_goes_to_its_start_angle():
    motor = TiltMotor(TiltMotorConfig(initial_deg=60.0))
    motor.run_plan(sweep_plan(70.0, 50.0))
    drive(motor, 2.0)
    # 10 deg up (1.43 s), then 20 deg down (2.86 s): 4.29 s in all
    assert motor.tilt_at(10.0 / 7.0) == pytest.approx(70.0, abs=1e-9)
    drive(motor, 2.0, t0_s=2.0)
    assert motor.angle_deg == pytest.approx(70.0 - 7.0 * (4.0 - 10.0 / 7.0), abs=1e-9)


def test_hold_then_sweep():
    motor = TiltMotor()
    motor.run_plan([*hold_plan(1.0), MoveTo(20.0)])
    drive(motor, 2.0)
    assert motor.tilt_at(0.99) == 90.0
    assert motor.tilt_at(2.0) == pytest.approx(83.0, abs=1e-9)
    assert Hold(0.5).duration_s == 0.5


def test_command_cancels_the_plan():
    motor = TiltMotor()
    motor.run_plan(sweep_plan(90.0, 20.0))
    drive(motor, 1.0)
    motor.command(85.0)
    drive(motor, 1.0, t0_s=1.0)
    assert motor.angle_deg == pytest.approx(85.0, abs=1e-9) and motor.idle


def test_tilt_samples_at_50_hz_from_the_start():
    motor = TiltMotor()
    motor.command(20.0)
    samples = drive(motor, 1.0, t0_s=0.5)
    times = np.array([s.t_s for s in samples])
    assert len(samples) == 51
    np.testing.assert_allclose(times, 0.5 + 0.02 * np.arange(51), atol=1e-12)
    expected = np.deg2rad(90.0 - 7.0 * (times - 0.5))
    np.testing.assert_allclose([s.tilt_rad for s in samples], expected, atol=1e-12)


def test_history_is_trimmed_but_recent_times_interpolate():
    motor = TiltMotor(TiltMotorConfig(history_s=0.5))
    motor.command(20.0)
    drive(motor, 5.0)
    assert len(motor._knots_t) < 300
    recent = np.linspace(4.5, 5.0, 11)
    np.testing.assert_allclose(motor.tilt_at(recent), 90.0 - 7.0 * recent, atol=1e-9)


@pytest.mark.parametrize(
    ("field", "value"),
    [("rate_deg_s", 0.0), ("min_deg", 95.0), ("initial_deg", 10.0), ("sample_hz", math.inf)],
)
def test_bad_config_is_refused(field, value):
    with pytest.raises(ConfigError, match=field):
        TiltMotorConfig(**{field: value})
