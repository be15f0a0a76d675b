"""The slip_ramp scenario end to end in direct mode (``--mode direct``) with the travel stage (about 10 s)."""

from __future__ import annotations

import math

import pytest

from scenarios.loader import load_scenario
from scenarios.runner_slip import run


@pytest.fixture(scope="module")
def slip_run(tmp_path_factory):
    """One run of the library scenario."""
    scn = load_scenario("slip_ramp")
    return scn, run(scn, tmp_path_factory.mktemp("slip"))


def test_scenario_is_hil_and_asks_for_slip(slip_run):
    scn, _ = slip_run
    assert scn.mode == "hil" and scn.estimator["slip"] is True
    assert scn.tilt.plan == "hold"
    assert scn.attitude_error.per_line is False


def test_slip_metrics_present_and_sane(slip_run):
    _, result = slip_run
    m = result["metrics"]
    assert m["lines_lost"] == 0
    assert m["false_alarms"] == 0
    assert m["travel_rmse_mm"] < 20.0
    assert m["slip_rmse"] < 0.2
    assert math.isfinite(m["warning_delay_s"]) and math.isfinite(m["stuck_delay_s"])
    assert m["slip_valid_fraction"] > 0.9
