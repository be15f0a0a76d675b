"""Known answers for the LRF geometry and the attitude compensation (equation 1)."""

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.geometry.compensation import LrfGeometry, level_points, rover_from_scan, scan_line_points
from estimator.protocols.samples import ScanLine
from tests.estimator.geometry.synthetic import floor_ranges_m, floor_ranges_mm

D45 = np.deg2rad(45.0)


def test_centre_beam_meets_floor_148_ahead():
    r = 1.48 * np.sqrt(2) - 0.1015
    p = rover_from_scan(np.array([r]), np.array([380]), D45)
    np.testing.assert_allclose(p, [[0.0, 1.48, 0.0]], atol=1e-12)


def test_horizontal_tilt_and_pan_directions():
    # tilt 90 deg looks forward at the mount height; step 380+360 (+90 deg) looks left (-X)
    p = rover_from_scan(np.array([2.0, 2.0]), np.array([380, 740]), np.pi / 2)
    np.testing.assert_allclose(p[0], [0.0, 2.1015, 1.48], atol=1e-12)
    np.testing.assert_allclose(p[1], [-2.0, 0.1015, 1.48], atol=1e-12)
    p0 = rover_from_scan(np.array([1.0]), np.array([0]), np.pi / 2)  # step 0: -95 deg, on the right
    assert p0[0, 0] > 0.99


def test_per_step_tilt_equals_scalar_tilt_per_point():
    rng = np.random.default_rng(3)
    steps = np.arange(0, 761, 20)
    r = rng.uniform(0.5, 5.0, len(steps))
    tilt = rng.uniform(0.3, 1.5, len(steps))
    together = rover_from_scan(r, steps, tilt)
    for i in range(len(steps)):
        np.testing.assert_allclose(together[i], rover_from_scan(r[i : i + 1], steps[i : i + 1], tilt[i])[0])


def test_level_floor_without_attitude_is_flat():
    tilt = np.deg2rad(50.0)
    p = rover_from_scan(floor_ranges_m(tilt, 0.0, 0.0), np.arange(761), tilt)
    ok = np.isfinite(p[:, 2])
    np.testing.assert_allclose(p[ok, 2], 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("roll_deg", "pitch_deg"), [(0.0, 8.0), (6.0, 0.0), (-4.0, 5.0), (3.0, -7.0)]
)
def test_compensation_flattens_tilted_rover(roll_deg, pitch_deg):
    roll, pitch = np.deg2rad([roll_deg, pitch_deg])
    for tilt_deg in (30.0, 45.0, 60.0):
        tilt = np.deg2rad(tilt_deg)
        line = ScanLine(t_s=0.0, ranges_mm=floor_ranges_mm(tilt, roll, pitch))
        pts = scan_line_points(line, tilt, roll, pitch)
        assert len(pts) > 300
        np.testing.assert_allclose(pts.compensated[:, 2], 0.0, atol=1e-9)
        assert np.abs(pts.uncompensated[:, 2]).max() > 0.05  # visibly displaced without compensation


def test_uncompensated_pitch_shows_as_a_slope():
    pitch = np.deg2rad(8.0)
    y, z = [], []
    for tilt in np.deg2rad([30.0, 45.0, 60.0]):
        pts = scan_line_points(ScanLine(0.0, floor_ranges_mm(tilt, 0.0, pitch)), tilt, 0.0, pitch)
        y.append(pts.uncompensated[:, 1])
        z.append(pts.uncompensated[:, 2])
    # nose up: the floor ahead appears below the rover's own XY plane, lower the farther ahead
    slope = np.polyfit(np.concatenate(y), np.concatenate(z), 1)[0]
    assert slope == pytest.approx(-np.tan(pitch), rel=1e-6)


def test_error_codes_are_dropped_and_mask_kept():
    tilt = np.deg2rad(45.0)
    ranges = floor_ranges_mm(tilt, 0.0, 0.0)
    ranges[[10, 380, 500]] = [1, 7, 99]
    line = ScanLine(0.0, ranges)
    pts = scan_line_points(line, np.full(761, tilt), 0.0, 0.0)
    assert not pts.valid[[10, 380, 500]].any()
    assert len(pts) == int(pts.valid.sum())
    assert 380 not in pts.steps and 381 in pts.steps


def test_cluster_and_first_step_index_the_right_pan():
    tilt = np.deg2rad(45.0)
    full = floor_ranges_mm(tilt, 0.0, 0.0)
    line = ScanLine(0.0, full[100:700:2], first_step=100, cluster=2)
    pts = scan_line_points(line, tilt, 0.0, 0.0)
    np.testing.assert_allclose(pts.compensated[:, 2], 0.0, atol=1e-9)
    np.testing.assert_array_equal(pts.steps[:3], [100, 102, 104])


def test_level_points_yaw_turns_about_z():
    p = level_points(np.array([[0.0, 1.0, 0.5]]), 0.0, 0.0, np.pi / 2)
    np.testing.assert_allclose(p, [[-1.0, 0.0, 0.5]], atol=1e-15)


@pytest.mark.parametrize(
    ("field", "value"),
    [("mount_height_m", -1.0), ("l_gap_m", -0.1), ("steps", 0), ("front_step", 761), ("step_deg", 0.0),
     ("mount_height_m", float("nan")), ("steps", 2000)],
)
def test_geometry_validation_names_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        LrfGeometry(**{field: value})
