"""A scenario runs either way for the attitude sensor: the onboard reads the AMU's serial text output
on its own pty instead of its CAN frames, and the run is judged the same."""

from __future__ import annotations

import pytest

from estimator.onboard.results import load_summary
from scenarios.format.criteria import evaluate_all
from scenarios.format.loader import load_scenario
from scenarios.runners.hil import run as run_hil
from tests.pace import HIL_SPEED, check_pace, pace_note

pytestmark = pytest.mark.paced


@pytest.mark.slow
def test_flat_standing_passes_with_the_amu_on_its_serial_port(tmp_path):
    scn = load_scenario("flat_standing", mode="hil")
    metrics = run_hil(scn, tmp_path, speed=HIL_SPEED, attitude="serial")["metrics"]
    check_pace(metrics, HIL_SPEED)
    failed = [c.message for c in evaluate_all(scn.criteria, metrics) if not c.passed]
    assert not failed, (failed, pace_note(metrics))
    assert metrics["attitude_interface"] == "serial" and metrics["lines_lost"] == 0
    stats = load_summary(tmp_path / "onboard")["can_stats"]
    assert stats["attitude_samples"] == 0, "no AMU frame came over CAN"
    assert stats["amu_serial"]["samples"] > 500 and stats["amu_serial"]["bad_lines"] == 0
    config = (tmp_path / "onboard" / "onboard.toml").read_text(encoding="utf-8")
    assert 'interface = "serial"' in config and "amu.pty" in config
