"""The travel/slip stage on synthetic LineResults built from the synthetic terrain."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from bench.rotations import attitude_matrix
from bench.terrain.analytic import AnalyticTerrain, beam_geometry, cast, pose_on
from estimator.errors import ConfigError
from estimator.geometry.pairing import Attitude
from estimator.mapping.odometry import Pose
from estimator.mapping.pipeline import LineResult
from estimator.slip.matchers.dense import DenseConfig
from estimator.slip.matchers.dense_fit import map_sigma_m
from estimator.slip.travel import TravelConfig, TravelStage, eq4_series, level_line, spline_series

V = 0.02
DT = 0.05


def _result(i, ter, pose, tilt, t_s, travel_m, rng, changed=False):
    """A LineResult as the pipeline gives it: points about the rover, placed at the odometry position."""
    r = cast(ter, pose, tilt) + rng.normal(0.0, 0.002, 761)
    c, u = beam_geometry(tilt)
    p_rover = c[None, :] + r[:, None] * u
    odo = np.array([0.0, travel_m, pose.z])
    unc = p_rover
    comp = p_rover @ attitude_matrix(pose.roll, pose.pitch, 0.0).T
    valid = np.isfinite(r)
    odo_pose = Pose(t_s, tuple(odo), 0.0, travel_m)
    return LineResult(i, t_s, tilt, Attitude(pose.roll, pose.pitch, 0.0), odo_pose, comp, unc,
                      np.arange(761), valid, changed)


@functools.cache
def _reference():
    """The synthetic terrain and its standing sweep (built once: the moving lines differ per test)."""
    ter = AnalyticTerrain.random(7)
    rng = np.random.default_rng(1)
    p0 = pose_on(ter, 0.0, 0.0)
    return ter, [_result(k, ter, p0, np.deg2rad(90 - 0.35 * k), 0.05 * k, 0.0, rng) for k in range(200)]


def _run(slip_of_t, n_moving=120, changed_every=0, config=None):
    ter, ref = _reference()
    rng = np.random.default_rng(2)
    y, cmd, t0 = 0.0, 0.0, 12.0
    moving, truth = [], []
    for k in range(n_moving):
        t = t0 + DT * k
        y += V * DT * (1 - slip_of_t(t - t0))
        cmd += V * DT
        pose = pose_on(ter, 0.0, y)
        changed = bool(changed_every and k % changed_every == 3)
        moving.append(_result(200 + k, ter, pose, np.deg2rad(45.0), t, cmd, rng, changed))
        truth.append(y)
    stage = TravelStage(ref, config)
    return stage, stage.run(moving), np.array(truth)


def test_no_slip_tracks_position_and_slip_zero():
    _, recs, truth = _run(lambda t: 0.0)
    y = np.array([r.travel.y_m for r in recs])
    ok = np.array([r.travel.valid for r in recs])
    assert ok.mean() > 0.9
    assert np.sqrt(np.mean((y - truth)[ok] ** 2)) < 0.005
    s = np.array([r.slip.slip for r in recs])[-40:]
    assert abs(np.nanmean(s)) < 0.1


def test_full_slip_is_seen():
    _, recs, _ = _run(lambda t: 1.0 if t > 1.0 else 0.0, n_moving=160)
    s = np.array([r.slip.slip for r in recs])
    assert np.nanmean(s[-30:]) > 0.8
    assert any(a.level >= 2 for r in recs for a in r.alarms)
    e4 = eq4_series(recs, 20)
    assert np.nanmean(e4[-20:]) > 0.7
    assert np.isfinite(spline_series(recs)[-10:]).all()


def test_attitude_changed_lines_are_not_used():
    _, recs, _ = _run(lambda t: 0.0, n_moving=40, changed_every=5)
    bad = [r for r in recs if not r.travel.valid]
    assert bad and all("attitude changed" in r.travel.reason for r in bad)
    assert len(bad) == 8


def test_level_line_about_origin():
    ter = AnalyticTerrain.flat()
    rng = np.random.default_rng(0)
    res = _result(0, ter, pose_on(ter, 0.0, 0.0), np.deg2rad(45.0), 0.0, 0.3, rng)
    line = level_line(res, np.asarray(res.pose.position))
    assert np.nanmedian(line.points[:, 1]) == pytest.approx(1.48, abs=0.02)


def test_config_errors():
    with pytest.raises(ConfigError, match="eq4_lines"):
        TravelConfig(eq4_lines=-1)
    with pytest.raises(ConfigError, match="alarm_max_sigma"):
        TravelConfig(alarm_max_sigma=0.0)
    with pytest.raises(ConfigError, match="TravelConfig: matcher: 'nope' is not a valid choice; allowed:"):
        TravelStage([], TravelConfig(matcher="nope"))


def test_alarms_wait_for_the_filter_start_transient():
    """Stuck from the first moving line: no alarm while the slip std exceeds alarm_max_sigma, then stuck."""
    stage, recs, _ = _run(lambda t: 1.0, n_moving=100)
    cap = stage.config.alarm_max_sigma
    early = [r for r in recs if r.slip.valid and r.slip.sigma > cap]
    assert early and max(r.slip.slip for r in early) >= 0.3  # the transient would have raised one
    assert all(not r.alarms for r in early)
    raised = [(r.t_s, a) for r in recs for a in r.alarms]
    assert raised and all(a.sigma <= cap for _, a in raised)
    assert max(a.level for _, a in raised) == 3
    t_first = raised[0][0] - recs[0].t_s
    assert t_first <= 3.0


def test_dense_sigma_grows_where_y_is_weakly_observable():
    """The map-error term is height error / RMS slope along Y: 0.5 mm on a 0.05 slope is 10 mm."""
    hy = np.full(100, 0.05)
    assert map_sigma_m(hy, np.ones(100), 0.0005) == pytest.approx(0.010)
    assert map_sigma_m(np.r_[hy, -hy], np.ones(200), 0.0005) == pytest.approx(0.010)
    assert map_sigma_m(hy, np.ones(100), 0.0) == 0.0
    sig = {}
    for err in (0.0, 0.0005):
        cfg = TravelConfig(matcher_config=DenseConfig(map_height_error_m=err))
        _, recs, _ = _run(lambda t: 0.0, n_moving=20, config=cfg)
        sig[err] = np.array([r.travel.sigma_m for r in recs if r.travel.valid])
    assert sig[0.0].size == sig[0.0005].size > 15
    assert (sig[0.0005] > sig[0.0]).all()
    assert np.median(sig[0.0005]) > 2 * np.median(sig[0.0])


def test_moving_lines_are_placed_by_the_estimated_travel():
    """Under slip the odometry runs ahead; the placed lines sit at the measured travel, shape unchanged."""
    from estimator.slip.placement import place_all

    ter = _reference()[0]
    stage, recs, truth = _run(lambda t: 0.5, n_moving=100)
    rng = np.random.default_rng(5)
    lines = [_result(200 + k, ter, pose_on(ter, 0.0, truth[k]), np.deg2rad(45.0), r.t_s, 2 * truth[k], rng)
             for k, r in enumerate(recs)]
    out = place_all(list(zip(lines, recs, strict=True)), stage.origin)
    ok = np.isfinite(lines[-1].points_compensated).all(axis=1)
    shift = (out[-1].points_compensated - lines[-1].points_compensated)[ok]
    assert ok.sum() > 300 and np.allclose(shift, shift[0]) and shift[0][0] == pytest.approx(0.0, abs=1e-12)
    y = np.array([r.pose.position[1] for r in out]) - stage.origin[1]
    odo = np.array([r.pose.position[1] for r in lines]) - stage.origin[1]
    assert np.max(np.abs(odo - truth)) > 0.04
    assert np.max(np.abs(y - truth)) < 0.002
    assert np.isfinite([r.travel_sigma_m for r in out]).all()
