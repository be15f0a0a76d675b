"""The onboard travel/slip stage: config tables, per-line records and alarms written and read back."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bench.rotations import attitude_matrix
from bench.terrain.analytic import AnalyticTerrain, pose_on
from estimator.errors import ConfigError
from estimator.geometry.pairing import Attitude
from estimator.onboard.config import config_from_dict
from estimator.onboard.slip_stage import TRAVEL_FILE, OnboardSlip, load_records, travel_config
from estimator.slip.alarms import Level
from estimator.slip.travel import TravelConfig, reference_map
from tests.estimator.slip.test_travel import DT, V, _reference, _result

BASE = {"lrf": {"url": "loop://"}, "can": {"interface": "virtual", "channel": "x"}, "output": {"dir": "o"}}


def test_slip_and_alarm_tables_reach_the_travel_stage():
    cfg = config_from_dict({**BASE, "slip": {"enabled": True, "glr_threshold": 25.0, "alarm_max_sigma": 0.1},
                            "alarm": {"warning": 0.6, "persist_s": 0.5},
                            "estimator": {"attitude_change_threshold_deg": 2.5}})
    tc = travel_config(cfg)
    assert tc.slip_filter.glr_threshold == 25.0 and tc.alarm.warning == 0.6 and tc.alarm.persist_s == 0.5
    assert tc.alarm_max_sigma == 0.1
    assert cfg.estimator.attitude_change_threshold_deg == 2.5
    with pytest.raises(ConfigError, match=r"alarm\.warning: caution=0.3, warning=0.2, stuck=0.9: the"):
        config_from_dict({**BASE, "alarm": {"warning": 0.2}})
    with pytest.raises(ConfigError, match=r"slip\.gate_sigma: -1.0 is out of range; allowed 0 < value"):
        config_from_dict({**BASE, "slip": {"gate_sigma": -1.0}})
    with pytest.raises(ConfigError, match=r"slip\.alarm_max_sigma"):
        config_from_dict({**BASE, "slip": {"alarm_max_sigma": 0.0}})
    with pytest.raises(ConfigError, match=r"alarm\.panic: unknown key; valid keys: caution"):
        config_from_dict({**BASE, "alarm": {"panic": 0.99}})


def _noisy_attitude(results, sigma_deg: float, seed: int):
    """The same lines as the pipeline gives them with a measured roll and pitch off by a seeded random
    error per line: each line compensated (eq. 1) with its own measured attitude."""
    rng = np.random.default_rng(seed)
    out = []
    for r, (a, b) in zip(results, np.deg2rad(rng.normal(0.0, sigma_deg, (len(results), 2))), strict=True):
        att = Attitude(r.attitude.roll + a, r.attitude.pitch + b, 0.0)
        points = r.local_uncompensated @ attitude_matrix(att.roll, att.pitch, 0.0).T
        out.append(dataclasses.replace(r, attitude=att, local_compensated=points))
    return out


@pytest.mark.parametrize("seed", [3, 11])
def test_average_standing_reaches_the_onboard_reference_map(seed):
    assert travel_config(config_from_dict({**BASE, "slip": {"enabled": True}})).average_standing is True
    with pytest.raises(ConfigError, match=r"estimator\.average_standing: expected a boolean"):
        config_from_dict({**BASE, "estimator": {"average_standing": "false"}})
    _, clean = _reference()
    standing = _noisy_attitude(clean, 0.5, seed)
    clean_map, _ = reference_map(clean, TravelConfig())
    x, y = np.meshgrid(np.linspace(-1.0, 1.0, 21), np.linspace(1.5, 3.0, 16))
    x, y = x.ravel(), y.ravel()
    err_mm = {}
    for average in (True, False):
        cfg = config_from_dict({**BASE, "slip": {"enabled": True},
                                "estimator": {"average_standing": average}})
        assert travel_config(cfg).average_standing is average
        slip = OnboardSlip(travel_config(cfg))
        for r in standing:
            slip.add("reference", r)
        slip.add("moving", dataclasses.replace(standing[-1], index=999, t_s=standing[-1].t_s + DT))
        height = slip.stage.refmap.height(x, y)
        ok = np.isfinite(height) & np.isfinite(clean_map.height(x, y))
        assert ok.sum() > 100
        err_mm[average] = 1e3 * np.sqrt(np.mean((height[ok] - clean_map.height(x, y)[ok]) ** 2))
    # one mean attitude over 200 lines averages the sensor's error away; each line's own does not
    assert err_mm[True] < 0.3 * err_mm[False], err_mm


def test_full_slip_raises_every_level_and_the_records_round_trip(tmp_path):
    ter = AnalyticTerrain.random(7)
    rng = np.random.default_rng(1)
    p0 = pose_on(ter, 0.0, 0.0)
    slip = OnboardSlip(travel_config(config_from_dict({**BASE, "slip": {"enabled": True}})))
    assert slip.add("moving", _result(0, ter, p0, np.deg2rad(45.0), 0.0, 0.0, rng)) is None
    assert slip.no_reference == 1
    for k in range(200):
        slip.add("reference", _result(k, ter, p0, np.deg2rad(90 - 0.35 * k), 0.05 * k, 0.0, rng))
    y = cmd = 0.0
    for k in range(200):
        t = 12.0 + DT * k
        y += V * DT * (0.0 if t > 13.0 else 1.0)
        cmd += V * DT
        slip.add("moving", _result(200 + k, ter, pose_on(ter, 0.0, y), np.deg2rad(45.0), t, cmd, rng))
    alarms = slip.alarms()
    rising = [a.level for a in alarms if a.level > Level.NONE]
    assert rising == sorted(rising) and rising[-1] == Level.STUCK  # a step may raise several levels at once
    assert all(a.value >= a.threshold for a in alarms)
    summary = slip.summary()
    assert summary["lines"] == 200 and summary["alarms"][-1]["level"] == "stuck"
    slip.write(tmp_path)
    back = load_records(tmp_path)
    assert len(back) == 200
    assert [a.level for r in back for a in r.alarms] == [a.level for a in alarms]
    assert np.allclose([r.slip.slip for r in back], [r.slip.slip for r in slip.records], equal_nan=True)
    assert [r.travel.reason for r in back] == [r.travel.reason for r in slip.records]
    for key in ("sigma", "filter_sigma"):
        assert np.allclose([getattr(r.slip, key) for r in back], [getattr(r.slip, key) for r in slip.records],
                           equal_nan=True), key
    with np.load(tmp_path / TRAVEL_FILE) as data:  # a file written before the filter's own sigma was kept
        older = {k: data[k] for k in data.files if k != "slip_filter_sigma"}
    np.savez(tmp_path / TRAVEL_FILE, **older)
    assert np.allclose([r.slip.filter_sigma for r in load_records(tmp_path)],
                       [r.slip.sigma for r in slip.records], equal_nan=True)


def test_refining_slip_stage_builds_one_reference_map_and_no_second_slip_filter():
    """With refine_attitude the slip stage refines its lines on its own reference map (one map from the one
    sweep); the refinement's travel stage only matches: no slip filter, no alarms of its own."""
    from estimator.slip.refine import refine_config

    ter, ref = _reference()
    rng = np.random.default_rng(5)
    slip = OnboardSlip(TravelConfig(), refine=refine_config(1.0))
    for r in ref:
        slip.add("reference", r)
    moving = [_result(200 + k, ter, pose_on(ter, 0.0, V * DT * k), np.deg2rad(45.0), 12.0 + DT * k,
                      V * DT * k, rng) for k in range(12)]
    ready = []
    for line in moving:
        rec, out = slip.step("moving", line)
        assert rec is not None and rec.index == line.index
        ready += out
    ready += slip.flush()
    assert slip.refiner.stage.refmap is slip.stage.refmap and slip.refiner.stage.watch is None
    assert not any(r.slip.valid for r in slip.refiner.stage.records)
    assert [r.index for _, r in ready] == [r.index for r in moving]
    refined = slip.refinement_summary()
    assert refined["refined"] + refined["kept_sensor_attitude"] == 12 and refined["refined"] > 0
    assert any(not np.array_equal(a.local_compensated, b.local_compensated)
               for (_, a), b in zip(ready, moving, strict=True))  # the placed lines are the refined ones
    slip.new_reference()
    assert slip.refiner is None and slip.refinement_summary()["refined"] == refined["refined"]
