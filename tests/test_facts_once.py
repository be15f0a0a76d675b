"""Facts the onboard, the ground tool and the scenarios share are written once; these tie every user.

Each test names the one home of a fact and checks that every place that needs it reads it there.
"""

from __future__ import annotations

import argparse
import inspect

import pytest

from estimator.errors import ConfigError
from estimator.onboard.config import SWEEPING_PLANS, TILT_PLANS, PlanConfig, TelemetryConfig
from estimator.protocols.telemetry import LEVEL_THRESHOLDS, LEVELS
from estimator.slip.alarms import AlarmConfig, Level
from estimator.validation import field_specs
from gse import cli as gse_cli
from gse.link.downlink import Downlink
from gse.link.uplink import Uplink
from gse.models.ground import GroundModel
from scenarios.cli.main import _endpoint
from scenarios.format import schema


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



def test_the_scenario_tilt_plans_are_the_onboards():
    """A scenario's [tilt] plan is handed to the onboard as is: one list of plans, one of those that move."""
    assert schema.TILT_PLANS is TILT_PLANS and schema.SWEEPING_PLANS is SWEEPING_PLANS
    assert field_specs(schema.TiltConfig)["plan"].schema["enum"] == list(TILT_PLANS)
    assert field_specs(PlanConfig)["moving"].schema["enum"] == list(TILT_PLANS)
    assert set(SWEEPING_PLANS) < set(TILT_PLANS) and not hasattr(schema, "MOVING_PLANS")


def test_every_host_port_is_parsed_by_the_one_function():
    """The onboard's send_to, rover-bench --telemetry-to and the ground tool's addresses refuse alike."""
    tail = "allowed 'host:port' with a port in 1..65535"
    with pytest.raises(ConfigError) as onboard:
        TelemetryConfig(send_to=("127.0.0.1:0",))
    with pytest.raises(argparse.ArgumentTypeError) as cli:
        _endpoint("127.0.0.1:0")
    with pytest.raises(ConfigError) as rover:
        Uplink(None, "127.0.0.1:0")
    with pytest.raises(ConfigError) as listen:
        Downlink("127.0.0.1")
    assert str(onboard.value).endswith(f"'127.0.0.1:0': {tail}")
    assert str(cli.value) == f"'127.0.0.1:0': {tail}"
    assert str(rover.value) == f"rover command address '127.0.0.1:0': {tail}"
    assert str(listen.value) == ("downlink address '127.0.0.1': allowed 'host:port' with a port in 0..65535 "
                                 "(0: any free port)")
