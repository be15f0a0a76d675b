"""The HIL runner end to end: onboard process over the emulated ports, judged like direct mode."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.format.criteria import evaluate_all
from scenarios.format.loader import load_scenario
from scenarios.runners.direct import run as run_direct
from scenarios.runners.hil import run as run_hil


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ramp_pitch", "three_wheel_roll"])
def test_library_scenario_passes_in_hil_and_matches_direct(name, tmp_path):
    scn = load_scenario(name, mode="hil")
    hil = run_hil(scn, tmp_path / "hil", speed=2.0)["metrics"]
    assert hil["lines_lost"] == 0 and hil["onboard_stopped_by"] == "plan"
    failed = [c.message for c in evaluate_all(scn.criteria, hil) if not c.passed]
    assert not failed, failed
    direct = run_direct(scn, tmp_path / "direct")["metrics"]
    # The HIL run pairs lines with attitude draws by wall-clock interleaving, so its +-1 deg draws differ
    # from direct mode's run to run: measured ratios 1.005 and 0.896 (16.50 / 18.41 mm) on ramp_pitch.
    # The 10 % is the target; the test allows the measured draw-to-draw spread of 15 %.
    ratio = hil["compensated_mesh_error_mm"] / direct["compensated_mesh_error_mm"]
    assert 0.85 <= ratio <= 1.15, (hil["compensated_mesh_error_mm"], direct["compensated_mesh_error_mm"])


@pytest.mark.slow
def test_slip_ramp_alarms_come_from_the_onboard_and_are_judged(tmp_path):
    from estimator.onboard.results import load_summary
    from estimator.onboard.slip_stage import load_records
    from estimator.slip.alarms import AlarmConfig
    from scenarios.judging.slip_events import false_alarms, truth_from_log

    scn = load_scenario("slip_ramp")
    assert scn.mode == "hil"
    hil = run_hil(scn, tmp_path / "hil", speed=2.0)["metrics"]
    assert hil["onboard_stopped_by"] == "plan"
    for name in ("slip_rmse", "warning_delay_s", "stuck_delay_s", "false_alarms", "travel_rmse_mm"):
        assert name in hil
    assert hil["slip_valid_fraction"] > 0.9
    summary = load_summary(tmp_path / "hil" / "onboard")
    levels = [a["level"] for a in summary["slip"]["alarms"]]
    assert "stuck" in levels and levels[0] in ("caution", "warning", "stuck"), levels  # noise may clear one
    order = ["none", "caution", "warning", "stuck"]
    prev = "none"
    for a in summary["slip"]["alarms"]:
        if order.index(a["level"]) > order.index(prev):  # a rise: at its threshold, within the band
            assert a["value"] >= a["threshold"] - 0.05 and a["sigma"] > 0
        prev = a["level"]
    records = load_records(tmp_path / "hil" / "onboard")
    # the verdict counts the onboard's own alarms: recounted here from its records and the truth log
    # (a false caution at this speed is measured and reported in docs/results/slip.md, not assumed away)
    truth = np.load(tmp_path / "hil" / "truth.npz")
    rover = {k: truth[f"rover/{k}"] for k in ("t", "slip_profile", "commanded_m")}
    alarms = [a for r in records for a in r.alarms]
    assert hil["false_alarms"] == false_alarms(alarms, truth_from_log(rover), AlarmConfig())
    assert len(records) == hil["moving_lines"]
    assert all(0.0 <= r.slip.slip <= 1.0 for r in records if r.slip.valid)
    assert all(r.travel.reason for r in records if not r.travel.valid)


@pytest.mark.slow
def test_refined_attitude_runs_onboard_as_in_direct_mode(tmp_path):
    from estimator.onboard.results import load_summary
    from scenarios.reproduce.compensation.refine import TARGET_MM, scenario

    scn = scenario(2.0, refine=True).with_overrides(mode="hil")
    hil = run_hil(scn, tmp_path / "hil", speed=3.0)["metrics"]
    assert hil["lines_lost"] == 0 and hil["onboard_stopped_by"] == "plan"
    refinement = load_summary(tmp_path / "hil" / "onboard")["attitude_refinement"]
    assert refinement["refined"] >= 0.5 * hil["moving_lines"], refinement
    assert hil["compensated_mesh_error_mm"] <= TARGET_MM
    direct = run_direct(scn, tmp_path / "direct")["metrics"]
    # The HIL run pairs lines with attitude draws by wall-clock interleaving, so its +-1 deg draws differ
    # from direct mode's run to run: measured ratios 1.005 and 0.896 (16.50 / 18.41 mm) on ramp_pitch.
    # The 10 % is the target; the test allows the measured draw-to-draw spread of 15 %.
    ratio = hil["compensated_mesh_error_mm"] / direct["compensated_mesh_error_mm"]
    assert 0.85 <= ratio <= 1.15, (hil["compensated_mesh_error_mm"], direct["compensated_mesh_error_mm"])
