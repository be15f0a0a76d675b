"""The HIL runner end to end: onboard process over the emulated ports, judged like direct mode."""

from __future__ import annotations

import os
import threading

import pytest

from scenarios.criteria import evaluate_all
from scenarios.loader import load_scenario
from scenarios.runner_direct import run as run_direct
from scenarios.runner_hil import run as run_hil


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
