"""The travel/slip stage on synthetic LineResults built from the synthetic terrain."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.odometry import Pose as OdoPose
from estimator.pairing import Attitude
from estimator.pipeline import LineResult
from estimator.travel import TravelConfig, TravelStage, eq4_series, level_line, spline_series
from scenarios.synthetic_terrain import Terrain, beam_geometry, cast, pose_on, rot

V = 0.02
DT = 0.05


def _result(i, ter, pose, tilt, t_s, travel_m, rng, changed=False):
    """A LineResult as the pipeline gives it: start-level points about the odometry position."""
    r = cast(ter, pose, tilt) + rng.normal(0.0, 0.002, 761)
    c, u = beam_geometry(tilt)
    p_rover = c[None, :] + r[:, None] * u
    odo = np.array([0.0, travel_m, pose.z])
    unc = p_rover + odo
    comp = p_rover @ rot(pose.roll, pose.pitch, 0.0).T + odo
    valid = np.isfinite(r)
    odo_pose = OdoPose(t_s, tuple(odo), 0.0, travel_m)
    return LineResult(i, t_s, tilt, Attitude(pose.roll, pose.pitch, 0.0), odo_pose, comp, unc,
                      np.arange(761), valid, changed)


def _run(slip_of_t, n_moving=120, changed_every=0):
    ter = Terrain.random(7)
    rng = np.random.default_rng(1)
    p0 = pose_on(ter, 0.0, 0.0)
    ref = [_result(k, ter, p0, np.deg2rad(90 - 0.35 * k), 0.05 * k, 0.0, rng) for k in range(200)]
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
    stage = TravelStage(ref)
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
    ter = Terrain.flat()
    rng = np.random.default_rng(0)
    res = _result(0, ter, pose_on(ter, 0.0, 0.0), np.deg2rad(45.0), 0.0, 0.3, rng)
    line = level_line(res, np.asarray(res.pose.position))
    assert np.nanmedian(line.points[:, 1]) == pytest.approx(1.48, abs=0.02)


def test_config_errors():
    with pytest.raises(ConfigError, match="eq4_lines"):
        TravelConfig(eq4_lines=-1)
    with pytest.raises(ConfigError, match="unknown matcher"):
        TravelStage([], TravelConfig(matcher="nope"))
