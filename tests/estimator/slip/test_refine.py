"""Attitude refined by the scans: the dense fit's attitude beats the sensor's; the line is turned by it."""

import numpy as np
import pytest

from bench.terrain.analytic import AnalyticTerrain, pose_on
from estimator.errors import ConfigError
from estimator.geometry.pairing import Attitude
from estimator.mapping.odometry import Pose
from estimator.mapping.pipeline import LineResult
from estimator.slip.matchers.dense import DenseConfig
from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.reference.refmap import ReferenceMap
from estimator.slip.refine import AttitudeRefiner, StreamRefiner, refined_result
from estimator.slip.travel import TravelConfig
from estimator.slip.travel_estimate import AttitudeFit
from scenarios.runners.synthetic_lines import Sensor, reference_lines, scan_line, truth_offset

SENSOR_DEG = 2.0


def _fits(terrain, seed, n=10):
    """(sensor error, refined error) of roll and pitch (rad) over n lines, and how many had a fit."""
    p0 = pose_on(terrain, 0.0, 0.0)
    rng = np.random.default_rng(seed)
    rm = ReferenceMap.from_lines(reference_lines(terrain, p0, rng, Sensor(0.002)))
    dense = get_matcher("dense", DenseConfig(attitude_error_deg=SENSOR_DEG / np.sqrt(3)))
    sensor, refined = [], []
    for i in range(n):
        pose = pose_on(terrain, 0.0, 0.01 * (i + 1))
        line = scan_line(terrain, pose, np.deg2rad(rng.uniform(35, 60)), rng, Sensor(0.002, SENSOR_DEG))
        tru = truth_offset(pose, p0)
        prior = MatchPrior(tru[1] - 0.01, 0.01, 0.0, tru[2])
        est = dense.match(line, rm, prior)
        fit = est.attitude if est.valid else dense.fit_attitude(line, rm, prior)
        if fit is None:
            continue
        err = np.array([line.roll_rad - pose.roll, line.pitch_rad - pose.pitch])
        sensor.append(err)
        refined.append(err + np.array([fit.roll_rad, fit.pitch_rad]))
    return np.array(sensor), np.array(refined)


def _rms(a):
    return np.sqrt(np.mean(a**2, axis=0))


def test_fitted_attitude_beats_a_2_deg_sensor_on_rough_terrain():
    sensor, refined = _fits(AnalyticTerrain.random(103), seed=3)
    assert len(sensor) >= 8
    assert np.all(_rms(refined) < 0.35 * _rms(sensor)), (np.degrees(_rms(sensor)), np.degrees(_rms(refined)))


def test_flat_ground_still_gives_the_attitude():
    flat = AnalyticTerrain(0.0, 0.0, np.zeros((0, 4)), np.zeros((0, 4)))
    sensor, refined = _fits(flat, seed=5)
    assert len(sensor) >= 8  # Y is degenerate on flat ground, roll and pitch are not
    assert np.all(_rms(refined) < 0.35 * _rms(sensor)), (np.degrees(_rms(sensor)), np.degrees(_rms(refined)))


def _line(points, roll=0.0, pitch=0.0, t_s=1.0, position=(0.0, 0.5, 0.02)):
    pts = np.asarray(points, dtype=float)
    pose = Pose(t_s, position=tuple(position))
    return LineResult(0, t_s, 0.7, Attitude(roll, pitch, 0.0), pose, pts, pts,
                      np.arange(len(pts)), np.ones(len(pts), bool), False)


def test_refined_result_turns_about_the_rover_and_sets_the_fitted_height():
    line = _line([[0.0, 2.0, -0.02], [1.0, 2.0, -0.02]], roll=0.01, pitch=0.02)
    fit = AttitudeFit(0.01, -0.02, 0.3, 1e-3, 1e-3, 1e-3, z_m=0.05)
    out = refined_result(line, fit, origin=np.array([0.0, 0.0, 0.1]))
    assert out.attitude.pitch == pytest.approx(0.03, abs=1e-3)
    assert out.attitude.roll == pytest.approx(-0.01, abs=1e-3)
    rel = out.points_compensated - [0.0, 0.5, 0.15]  # about the rover, placed at origin z + fit z
    assert rel[0] == pytest.approx([0.0, 2.0 * np.cos(0.01) + 0.02 * np.sin(0.01),
                                    -0.02 * np.cos(0.01) + 2.0 * np.sin(0.01)], abs=1e-6)
    assert rel[1, 2] - rel[0, 2] == pytest.approx(np.sin(0.02), abs=1e-4)  # roll -0.02 lifts +X
    assert out.local_uncompensated is line.local_uncompensated and out.pose == line.pose  # the raw line kept


def test_stream_refiner_passes_lines_before_a_map_and_outside_the_sweeps():
    s = StreamRefiner()
    line = _line([[0.0, 2.0, 0.0]] * 50)
    assert s.add("moving", line) is line
    assert s.add("return", line) is line
    assert s.summary()["refined"] == 0 and s.summary()["no_reference_map"] == 1


def test_a_reference_sweep_without_points_leaves_the_lines_unrefined_and_says_why():
    s = StreamRefiner()
    s.add("reference", _line(np.full((5, 3), np.nan)))
    line = _line(np.c_[np.linspace(-1, 1, 50), np.full(50, 2.0), np.zeros(50)])
    assert s.add("moving", line) is line and s.add("moving", line) is line
    summary = s.summary()
    assert summary["no_reference_map"] == 2 and "no line with at least 2 valid points" in \
        summary["no_reference_map_reason"]
    s.new_reference()  # a new sweep may build a map again
    assert s.summary()["no_reference_map_reason"] == ""


def test_a_matcher_without_an_attitude_fit_is_refused():
    pts = np.c_[np.linspace(-1, 1, 50), np.full(50, 2.0), np.zeros(50)]
    with pytest.raises(ConfigError, match="fits the attitude"):
        AttitudeRefiner([_line(pts)], TravelConfig(matcher="M2"))
