"""The onboard travel/slip stage: config tables, per-line records and alarms written and read back."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.onboard.config import config_from_dict
from estimator.onboard.slip_stage import OnboardSlip, load_records, travel_config
from estimator.slip.alarms import Level
from scenarios.reproduce.synthetic_terrain import AnalyticTerrain, pose_on
from tests.estimator.slip.test_travel import DT, V, _result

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
