"""The HIL runner end to end: onboard process over the emulated ports, judged like direct mode.

slip_ramp's alarms in HIL mode are checked on the one slip_ramp run of test_telemetry_hil.py."""

from __future__ import annotations

import json

import pytest

from scenarios.cli.main import main
from scenarios.format.criteria import evaluate_all
from scenarios.format.loader import load_scenario
from scenarios.runners.direct import run as run_direct
from scenarios.runners.hil import run as run_hil
from tests.pace import HIL_SPEED, check_pace, pace_note

pytestmark = pytest.mark.paced


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ramp_pitch", "three_wheel_roll"])
def test_library_scenario_passes_in_hil_and_matches_direct(name, tmp_path):
    """The paper's experiments pass either way: `rover-bench run --mode direct`, and HIL at its
    measured error to 15 %."""
    code = main(["run", name, "--mode", "direct", "--out", str(tmp_path / "direct")])
    result = json.loads((tmp_path / "direct" / "result.json").read_text())
    assert code == 0, result["criteria"]
    assert result["passed"] and result["mode"] == "direct"
    direct = result["metrics"]
    assert direct["compensated_mesh_error_mm"] <= 25.0
    scn = load_scenario(name, mode="hil")
    hil = run_hil(scn, tmp_path / "hil", speed=HIL_SPEED)["metrics"]
    check_pace(hil, HIL_SPEED)
    assert hil["lines_lost"] == 0 and hil["onboard_stopped_by"] == "plan", pace_note(hil)
    failed = [c.message for c in evaluate_all(scn.criteria, hil) if not c.passed]
    assert not failed, (failed, pace_note(hil))
    # The draws are keyed (bench/draws.py): a HIL line has a direct line's attitude error. What differs is
    # when the onboard's commands take effect (its reaction on the wall clock, the plan's place on the line
    # grid), so the lines see the ground at slightly other tilts: docs/results/devices.md, one seed in HIL.
    # The 10 % is the target; the test allows 15 %, the spread measured before the draws were keyed.
    ratio = hil["compensated_mesh_error_mm"] / direct["compensated_mesh_error_mm"]
    assert 0.85 <= ratio <= 1.15, (hil["compensated_mesh_error_mm"], direct["compensated_mesh_error_mm"],
                                   pace_note(hil))


@pytest.mark.slow
def test_refined_attitude_runs_onboard_as_in_direct_mode(tmp_path):
    from estimator.onboard.results import load_summary
    from scenarios.reproduce.compensation.refine import TARGET_MM, scenario

    scn = scenario(2.0, refine=True).with_overrides(mode="hil")
    hil = run_hil(scn, tmp_path / "hil", speed=HIL_SPEED)["metrics"]
    check_pace(hil, HIL_SPEED)
    assert hil["lines_lost"] == 0 and hil["onboard_stopped_by"] == "plan", pace_note(hil)
    refinement = load_summary(tmp_path / "hil" / "onboard")["attitude_refinement"]
    assert refinement["refined"] >= 0.5 * hil["moving_lines"], refinement
    assert hil["compensated_mesh_error_mm"] <= TARGET_MM
    direct = run_direct(scn, tmp_path / "direct")["metrics"]
    # The draws are keyed (bench/draws.py): a HIL line has a direct line's attitude error. What differs is
    # when the onboard's commands take effect (its reaction on the wall clock, the plan's place on the line
    # grid), so the lines see the ground at slightly other tilts: docs/results/devices.md, one seed in HIL.
    # The 10 % is the target; the test allows 15 %, the spread measured before the draws were keyed.
    ratio = hil["compensated_mesh_error_mm"] / direct["compensated_mesh_error_mm"]
    assert 0.85 <= ratio <= 1.15, (hil["compensated_mesh_error_mm"], direct["compensated_mesh_error_mm"],
                                   pace_note(hil))
