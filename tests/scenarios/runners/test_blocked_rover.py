"""A rover the terrain stops is judged stuck, not falsely alarmed: `rover-bench run` on a file of its own."""

import json
import subprocess

import pytest

from tests.processes import script
from tests.scenario_files import user_scenario


@pytest.fixture(scope="module")
def metrics(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """No slip imposed, 5 cm/s for 60 s on terrain seed 400: the terrain stops the rover at about 2.2 m while
    its wheels turn; the run's metrics (direct mode, as a user runs it)."""
    folder = tmp_path_factory.mktemp("blocked_rover")
    path = user_scenario(folder / "blocked_rover.toml", "slip_ramp", name='"blocked_rover"', seed="400",
                         duration_s="60", speed_m_s="0.05", profile="[]")
    out = folder / "out"
    done = subprocess.run([script("rover-bench"), "run", str(path), "--mode", "direct", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert "blocked_rover" in done.stdout, done.stderr[-2000:]
    return json.loads((out / "result.json").read_text())["metrics"]


@pytest.mark.slow
def test_the_stuck_alarm_on_a_rover_the_terrain_stops_is_not_false(metrics: dict):
    """The onboard raises the stuck alarm; the judge's truth there is the rover's own slip
    (truth_blocked_s), so the alarm is no false alarm."""
    assert metrics["truth_blocked_s"] > 5.0, metrics["truth_blocked_s"]
    assert metrics["stuck_rises"] >= 1 and metrics["false_alarms"] == 0, metrics


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "known failure: slip RMSE 0.172 (limit 0.1). Once the terrain holds the rover at about 58 s the "
    "filter's jump test does not fire and the estimate climbs slowly (0.64 at 60.6 s, the stuck alarm at "
    "68.9 s); in direct mode before its codec pass (7e710ee: the wheel command 0.08 % off the wire's, the "
    "attitude without the AMU's counts) the jump fired at 59.25 s and the RMSE was 0.088: the detector "
    "is marginal here, because the rover is held at the far end of its reference map, where the per-line "
    "position error is 27-42 mm RMS (6-8 mm over the first metre; docs/results/slip.md)"))
def test_the_slip_estimate_follows_a_rover_the_terrain_stops(metrics: dict):
    """The slip estimate follows the rover's own slip (1 once the terrain holds it): its RMSE is small
    (0.037 before the keyed draws, 0.088 or 0.172 since, as the jump test fires or not)."""
    assert metrics["slip_rmse"] < 0.1, metrics["slip_rmse"]
