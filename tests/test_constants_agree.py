"""The onboard software's constants (estimator/constants.py) agree with the bench's truth copy.

The bench keeps its own copy on purpose (it must not import the estimator beyond its codecs); this
test is what keeps the two from drifting apart. Each check compares two independently written
values, so changing either side alone fails here.
"""

from __future__ import annotations

import inspect
import math

import pytest

from bench.rover import dims
from bench.sensors.lrf import LrfModelConfig
from bench.world import WorldConfig
from estimator import constants
from estimator.geometry.compensation import DEFAULT_GEOMETRY
from estimator.mapping.odometry import OdometryConfig
from estimator.onboard.config import CanConfig, EstimatorOptions
from firmware_sim.backends import flat_floor_ranges_mm


@pytest.mark.parametrize(("estimator_value", "bench_value"), [
    (constants.TREAD_M, dims.TREAD_M),
    (constants.WHEEL_BASE_M, dims.WHEEL_BASE_M),
    (constants.WHEEL_RADIUS_M, dims.WHEEL_RADIUS_M),
    (constants.WHEEL_COUNTS_PER_REV, WorldConfig.counts_per_rev),
    (constants.LRF_MOUNT_HEIGHT_M, LrfModelConfig.mount_height_m),
    (constants.LRF_L_GAP_M, LrfModelConfig.l_gap_m),
    (constants.LRF_STEP_DEG, LrfModelConfig.step_deg),
    (constants.LRF_STEPS, LrfModelConfig.steps),
    (constants.LRF_ROTATION_S, LrfModelConfig.rotation_s),
    (-constants.LRF_FRONT_STEP * constants.LRF_STEP_DEG, LrfModelConfig.first_step_deg),
], ids=["tread", "wheel_base", "wheel_radius", "counts_per_rev", "mount_height", "l_gap", "step_deg",
        "steps", "rotation_s", "first_step_deg"])
def test_estimator_and_bench_agree(estimator_value, bench_value):
    assert math.isclose(estimator_value, bench_value, rel_tol=0, abs_tol=1e-12)


def test_wheel_names_are_one_tuple_on_both_sides():
    """Both sides name the wheels as motors.dbc does, in the same order: no map between them."""
    assert constants.WHEEL_NAMES == dims.WHEEL_NAMES
    assert tuple(dims.WHEEL_XY_M) == constants.WHEEL_NAMES
    assert CanConfig("virtual", "x").wheels == constants.WHEEL_NAMES


def test_wheel_positions_follow_the_dimensions():
    xy = dims.WHEEL_XY_M
    assert xy["FR"][0] - xy["FL"][0] == pytest.approx(constants.TREAD_M)
    assert xy["FL"][1] - xy["RL"][1] == pytest.approx(constants.WHEEL_BASE_M)


def test_estimator_defaults_use_the_constants():
    """Every estimator default that describes the rover is the constant, not a second literal."""
    assert DEFAULT_GEOMETRY.mount_height_m == constants.LRF_MOUNT_HEIGHT_M
    assert DEFAULT_GEOMETRY.l_gap_m == constants.LRF_L_GAP_M
    assert DEFAULT_GEOMETRY.step_deg == constants.LRF_STEP_DEG
    assert OdometryConfig().wheel_radius_m == EstimatorOptions().wheel_radius_m == constants.WHEEL_RADIUS_M
    assert OdometryConfig().counts_per_rev == CanConfig("virtual", "x").counts_per_rev


def test_scripted_floor_uses_the_same_mount():
    """The emulators' scripted flat floor (its own copy) sees the floor where the estimator puts it."""
    params = inspect.signature(flat_floor_ranges_mm).parameters
    assert params["height_m"].default == constants.LRF_MOUNT_HEIGHT_M
    assert params["l_gap_m"].default == constants.LRF_L_GAP_M


def test_bench_step_time_and_line_period_agree():
    """The bench's step time and line period (its own arithmetic) are the codec's LRF_STEP_S and rotation."""
    lrf = LrfModelConfig()
    assert lrf.step_s == pytest.approx(constants.LRF_STEP_S, rel=1e-12)
    assert lrf.rotation_s == constants.LRF_ROTATION_S == 60.0 / constants.LRF_SCAN_RPM
    assert lrf.steps == constants.LRF_LAST_STEP - constants.LRF_FIRST_STEP + 1


def test_scan_geometry_is_the_sensors_own_parameters():
    """The step facts are the UXM's PP answer (AMIN, AMAX, AFRT, ARES, SCAN), 0.25 deg a step."""
    assert (constants.LRF_FIRST_STEP, constants.LRF_LAST_STEP, constants.LRF_FRONT_STEP) == (0, 760, 380)
    assert (constants.LRF_STEPS_PER_REV, constants.LRF_SCAN_RPM) == (1440, 1200)
    assert math.isclose(constants.LRF_STEP_RAD, 2 * math.pi / constants.LRF_STEPS_PER_REV, rel_tol=1e-15)


def test_emulator_driver_and_codec_use_the_one_scan_range():
    """The SCIP emulator's PP, the codec's command defaults and the driver's stream are the same steps."""
    from estimator.drivers.scip_driver import ScipDriver
    from estimator.protocols.scip import UXM_RULES, GdCommand, MdCommand
    from estimator.slip.filter import LINE_S
    from firmware_sim.scip.sensor import ScipSensorConfig

    sensor = ScipSensorConfig()
    assert (sensor.amin, sensor.amax, sensor.afrt) == (
        constants.LRF_FIRST_STEP, constants.LRF_LAST_STEP, constants.LRF_FRONT_STEP)
    assert (sensor.ares, sensor.scan_rpm) == (constants.LRF_STEPS_PER_REV, constants.LRF_SCAN_RPM)
    assert (UXM_RULES.amin, UXM_RULES.amax) == (constants.LRF_FIRST_STEP, constants.LRF_LAST_STEP)
    for command in (GdCommand(), MdCommand()):
        assert command.n_values() == constants.LRF_STEPS
    params = inspect.signature(ScipDriver.start_stream).parameters
    assert params["start"].default == constants.LRF_FIRST_STEP
    assert params["end"].default == constants.LRF_LAST_STEP
    assert LINE_S == constants.LRF_ROTATION_S
