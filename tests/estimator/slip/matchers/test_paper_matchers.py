"""Known answers for the paper's matchers M-1 and M-2: a single bump, exact shifts, no noise."""

import dataclasses
import math

import numpy as np
import pytest

from bench.terrain.analytic import AnalyticTerrain, pose_on
from estimator.slip.matchers.paper import (
    FeatureMatchConfig,
    _argmin_middle,
    contact_candidates,
    profile_heights,
)
from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.reference.refmap import ReferenceMap
from scenarios.runners.synthetic_lines import Sensor, reference_lines, scan_line, truth_offset

STEP_M = 0.002
BUMP = AnalyticTerrain(0.0, 0.0, np.zeros((0, 4)), np.array([[0.2, 0.3, 2.5, 0.3]]))
"""Flat ground with one Gaussian bump 0.2 m high at (0.3, 2.5): the rover near the origin stays level."""


@pytest.fixture(scope="module")
def bump_map():
    p0 = pose_on(BUMP, 0.0, 0.0)
    return p0, ReferenceMap.from_lines(reference_lines(BUMP, p0, np.random.default_rng(0), Sensor(0.0)))


def _line_at(y_m, tilt_deg, seed=1):
    pose = pose_on(BUMP, 0.0, y_m)
    return pose, scan_line(BUMP, pose, np.deg2rad(tilt_deg), np.random.default_rng(seed), Sensor(0.0))


@pytest.mark.parametrize("features", ["F1", "F2"])
@pytest.mark.parametrize("method", ["M1", "M2"])
def test_single_bump_exact_shift_found_to_the_step(bump_map, method, features):
    p0, rm = bump_map
    m = get_matcher(method, FeatureMatchConfig(n_features=10, features=features, step_m=STEP_M))
    errs = []
    for i, tilt in enumerate((50, 53, 56, 59)):
        y_true = 0.0137 + 0.0071 * i  # off the search grid
        pose, line = _line_at(y_true, tilt)
        tru = truth_offset(pose, p0)
        assert abs(pose.pitch) < 1e-9 and abs(tru[2]) < 1e-9
        est = m.match(line, rm, MatchPrior(y_true - 0.004, 0.004))
        assert est.valid, est.reason
        errs.append(est.y_m - tru[1])
    assert np.max(np.abs(errs)) < STEP_M, errs


def test_shift_sign_forward_travel_is_positive(bump_map):
    _, rm = bump_map
    for name in ("M1", "M2"):
        _, line = _line_at(0.05, 58)
        matcher = get_matcher(name, FeatureMatchConfig(attitude_error_deg=3.0))
        est = matcher.match(line, rm, MatchPrior(0.0, 0.05))
        assert est.valid and abs(est.y_m - 0.05) < STEP_M and est.d_m > 0.04


def test_equation_3_divides_by_cos_pitch(bump_map):
    _, rm = bump_map
    _, line = _line_at(0.03, 58)
    pitch = 0.1
    line = dataclasses.replace(line, pitch_rad=pitch)
    prior = MatchPrior(0.02, 0.01, 0.0, -0.01 * math.tan(pitch))  # z prior is 0 at the truth
    for name in ("M1", "M2"):
        est = get_matcher(name).match(line, rm, prior)
        assert abs(est.y_m - 0.03) < STEP_M
        assert est.d_m == pytest.approx((est.y_m - 0.02) / math.cos(pitch), rel=1e-12)
        assert est.d_m > est.y_m - 0.02


def test_flat_ground_both_flag_no_estimate():
    flat = AnalyticTerrain.flat()
    p0 = pose_on(flat, 0.0, 0.0)
    rm = ReferenceMap.from_lines(reference_lines(flat, p0, np.random.default_rng(0), Sensor(0.0)))
    line = scan_line(flat, pose_on(flat, 0.0, 0.01), np.deg2rad(50), np.random.default_rng(1), Sensor(0.0))
    for name in ("M1", "M2"):
        est = get_matcher(name).match(line, rm, MatchPrior(0.0, 0.02))
        assert not est.valid and est.reason


def test_m2z_sees_through_a_roll_and_pitch_lift_the_paper_m2_cost_does_not(bump_map):
    _, rm = bump_map
    _, line = _line_at(0.03, 57)
    p = line.points.copy()
    p[:, 2] += 0.02 + np.deg2rad(1.0) * p[:, 0]  # what a 1 deg roll error and a pitch lift do to the heights
    line = dataclasses.replace(line, points=p)
    cfg = FeatureMatchConfig(attitude_error_deg=1.0)
    est = get_matcher("M2z", cfg).match(line, rm, MatchPrior(0.02, 0.01))
    plain = get_matcher("M2", cfg).match(line, rm, MatchPrior(0.02, 0.01))
    assert abs(est.y_m - 0.03) < STEP_M
    assert not plain.valid or abs(plain.y_m - 0.03) > 5 * STEP_M


def test_profile_heights_interpolate_the_reference_surface():
    plane = AnalyticTerrain(0.03, -0.05, np.zeros((0, 4)), np.zeros((0, 4)))
    p0 = pose_on(plane, 0.0, 0.0)
    rm = ReferenceMap.from_lines(reference_lines(plane, p0, np.random.default_rng(0), Sensor(0.0)))
    f = np.array([[0.4, 2.0, 0.0], [-1.1, 1.5, 0.0]])
    ys = np.array([-0.05, 0.0, 0.0333])
    h = profile_heights(f, ys, rm, MatchPrior(0.0, 0.0))
    x, y = f[:, :1] + np.zeros((1, 3)), f[:, 1:2] + ys[None, :]
    want = plane.z(x, y) - p0.z
    # the level frame of the standing rover is turned by its attitude: compare shapes, not offsets
    assert np.allclose(h - h[:, :1], want - want[:, :1], atol=2e-3)
    assert np.isnan(profile_heights(np.array([[0.0, 50.0, 0.0]]), ys, rm, MatchPrior(0.0, 0.0))).all()


def test_contact_candidates_crossing_tangent_flat_and_end():
    ys = np.arange(0.0, 0.1001, 0.002)
    assert contact_candidates(0.5 * (ys - 0.0371), ys) == pytest.approx([0.0371], abs=1e-12)
    near_miss = -0.001 - 20.0 * (ys - 0.05) ** 2  # touches just below zero at 0.05: a tangent
    assert contact_candidates(near_miss, ys) == pytest.approx([0.05])
    two = 0.0005 - 20.0 * (ys - 0.05) ** 2  # peak just above: both crossings are candidates
    c = contact_candidates(two, ys)
    assert c.size == 2 and c[0] < 0.05 < c[1] and abs(c.mean() - 0.05) < 1e-3
    assert contact_candidates(np.full_like(ys, 1e-4), ys).size == 0  # flat profile: no position
    assert contact_candidates(0.01 * (ys + 0.001), ys).size == 0  # miss at the range end
    assert contact_candidates(np.where(ys > 0.05, np.nan, 0.5 * (ys - 0.02)), ys) == pytest.approx([0.02])


def test_ties_take_the_middle_of_the_first_flat_run():
    assert _argmin_middle(np.array([3.0, 1.0, 1.0, 1.0, 1.0, 5.0, 1.0])) == 3
    assert _argmin_middle(np.array([2.0, 0.5, 3.0])) == 1
