"""Facts the onboard, the ground tool and the scenarios share are written once; these tie every user.

Each test names the one home of a fact and checks that every place that needs it reads it there.
"""

from __future__ import annotations

import inspect

from estimator.protocols.telemetry import LEVEL_THRESHOLDS, LEVELS
from estimator.slip.alarms import AlarmConfig, Level
from gse import cli as gse_cli
from gse.models.ground import GroundModel


def test_level_thresholds_name_each_raised_level():
    assert set(LEVEL_THRESHOLDS) == {lvl for lvl in LEVELS if lvl > 0} == {int(lvl) for lvl in Level if lvl}
    values = list(LEVEL_THRESHOLDS.values())
    assert values == sorted(values) and len(set(values)) == len(values)


def test_onboard_alarm_defaults_are_the_level_thresholds():
    cfg = AlarmConfig()
    assert {int(lvl): cfg.threshold(lvl) for lvl in Level if lvl} == dict(LEVEL_THRESHOLDS)


def test_ground_tool_defaults_are_the_level_thresholds():
    args = gse_cli.build_parser().parse_args([])
    assert gse_cli._thresholds(args.thresholds) == dict(LEVEL_THRESHOLDS)
    stuck_default = inspect.signature(GroundModel).parameters["stuck_threshold"].default
    assert stuck_default == LEVEL_THRESHOLDS[Level.STUCK]

