"""One seed, one run: two HIL runs of a short nodding drive, as a user runs them (``rover-bench run``),
see the same lines at the same tilts (the world waits for the onboard: bench/hil/lockstep.py), and the
plan starts at device time 0 in both, as in direct mode, whatever the host's load."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from estimator.onboard.results import load_line_results
from estimator.protocols.samples import LRF_ROTATION_S
from tests.processes import run_scenario_text

pytestmark = [pytest.mark.paced, pytest.mark.slow, pytest.mark.timeout(1800)]  # two HIL runs, a loaded host

SCENARIO = """
[scenario]
name = "one_seed_nod"
duration_s = 4
mode = "hil"
seed = 11

[terrain]
kind = "undulating"

[tilt]
reference = "none"
plan = "nod"
start_deg = 70
end_deg = 78
rate_deg_s = 7.0

[[criteria]]
metric = "lines_lost"
op = "=="
value = 0
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """The same scenario run twice in HIL, one after the other."""
    return [run_scenario_text(tmp_path_factory.mktemp(f"one_seed_{i}"), "one_seed_nod", SCENARIO, 900)
            for i in range(2)]


def tilts(run: Path) -> dict[int, float]:
    """Line number (its start over the line period) -> the line's tilt in degrees, of the moving sweep."""
    lines = load_line_results(run / "onboard", "moving")
    return {round(line.t_s / LRF_ROTATION_S): math.degrees(line.tilt_rad) for line in lines}


def test_the_plan_starts_at_device_time_zero_and_every_reply_came(runs: list[Path]):
    for run in runs:
        result = json.loads((run / "result.json").read_text(encoding="utf-8"))
        assert result["error"] is None, result["error"]
        metrics = result["metrics"]
        assert metrics["faults_origin_s"] == 0.0
        assert metrics["lockstep_waits"] >= 3  # the sweep's start and at least two nod ends
        assert metrics["lockstep_timeouts"] == 0


def test_two_runs_share_the_same_tilt_at_every_shared_line(runs: list[Path]):
    first, second = (tilts(run) for run in runs)
    shared = sorted(set(first) & set(second))
    assert len(shared) >= 0.95 * max(len(first), len(second)) > 60
    worst = max(abs(first[k] - second[k]) for k in shared)
    assert worst < 1e-6, f"tilts differ by up to {worst:.4f} deg"
