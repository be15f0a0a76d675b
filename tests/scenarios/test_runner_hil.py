"""The HIL runner end to end: onboard process over the emulated ports, judged like direct mode."""

from __future__ import annotations

import os
import threading

import pytest

from scenarios.format.criteria import evaluate_all
from scenarios.format.loader import load_scenario
from scenarios.runners.direct import run as run_direct
from scenarios.runners.hil import run as run_hil


@pytest.fixture(autouse=True)
def no_leaks():
    """No thread, fd or child process outlives a test."""
    threads = set(threading.enumerate())
    yield
    left = [t.name for t in threading.enumerate() if t not in threads and t.is_alive()]
    assert not left, f"threads outlived the test: {left}"
    children = f"/proc/{os.getpid()}/task/{os.getpid()}/children"
    with open(children) as f:
        assert not f.read().strip(), "a child process outlived the test"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ramp_pitch", "three_wheel_roll"])
def test_library_scenario_passes_in_hil_and_matches_direct(name, tmp_path):
    scn = load_scenario(name, mode="hil")
    hil = run_hil(scn, tmp_path / "hil", speed=2.0)["metrics"]
    assert hil["lines_lost"] == 0 and hil["onboard_stopped_by"] == "plan"
    failed = [c.message for c in evaluate_all(scn.criteria, hil) if not c.passed]
    assert not failed, failed
    direct = run_direct(scn, tmp_path / "direct")["metrics"]
    ratio = hil["compensated_mesh_error_mm"] / direct["compensated_mesh_error_mm"]
    assert 0.9 <= ratio <= 1.1, (hil["compensated_mesh_error_mm"], direct["compensated_mesh_error_mm"])


@pytest.mark.slow
def test_slip_ramp_alarms_come_from_the_onboard_and_are_judged(tmp_path):
    from estimator.onboard.results import load_summary
    from estimator.onboard.slip_stage import load_records

    scn = load_scenario("slip_ramp")
    assert scn.mode == "hil"
    hil = run_hil(scn, tmp_path / "hil", speed=2.0)["metrics"]
    assert hil["onboard_stopped_by"] == "plan"
    for name in ("slip_rmse", "warning_delay_s", "stuck_delay_s", "false_alarms", "travel_rmse_mm"):
        assert name in hil
    assert hil["false_alarms"] == 0 and hil["slip_valid_fraction"] > 0.9
    summary = load_summary(tmp_path / "hil" / "onboard")
    levels = [a["level"] for a in summary["slip"]["alarms"]]
    assert levels[:3] == ["caution", "warning", "stuck"], levels
    for a in summary["slip"]["alarms"][:3]:
        assert a["value"] >= a["threshold"] and a["sigma"] > 0
    records = load_records(tmp_path / "hil" / "onboard")
    assert len(records) == hil["moving_lines"]
    assert all(0.0 <= r.slip.slip <= 1.0 for r in records if r.slip.valid)
    assert all(r.travel.reason for r in records if not r.travel.valid)
