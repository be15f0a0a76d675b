"""A rover the terrain stops is judged stuck, not falsely alarmed: `rover-bench run` on a file of its own."""

import json
import subprocess

import pytest

from tests.processes import script
from tests.scenario_files import user_scenario


@pytest.mark.slow
def test_the_stuck_alarm_on_a_rover_the_terrain_stops_is_not_false(tmp_path):
    """No slip imposed, 5 cm/s for 60 s on terrain seed 400: the terrain stops the rover at about 2.2 m while
    its wheels turn. The onboard raises the stuck alarm; the judge's truth there is the rover's own slip
    (truth_blocked_s), so the alarm is no false alarm and the slip RMSE is small."""
    path = user_scenario(tmp_path / "blocked_rover.toml", "slip_ramp", name='"blocked_rover"', seed="400",
                         duration_s="60", speed_m_s="0.05", profile="[]")
    out = tmp_path / "out"
    done = subprocess.run([script("rover-bench"), "run", str(path), "--mode", "direct", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert "blocked_rover" in done.stdout, done.stderr[-2000:]
    metrics = json.loads((out / "result.json").read_text())["metrics"]
    assert metrics["truth_blocked_s"] > 5.0, metrics["truth_blocked_s"]
    assert metrics["stuck_rises"] >= 1 and metrics["false_alarms"] == 0, metrics
    assert metrics["slip_rmse"] < 0.1, metrics["slip_rmse"]
