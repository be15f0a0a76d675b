"""The direct-mode runner end to end: real PyBullet world, rays, sensor models and the estimator."""

from __future__ import annotations

import json

import pytest

from scenarios.cli.main import main
from scenarios.format.loader import load_scenario, loads_scenario
from scenarios.runners.direct import run

SHORT = """
[scenario]
name = "short_undulating"
duration_s = 2.0
seed = 5
mode = "direct"
[terrain]
kind = "undulating"
[tilt]
reference = "sweep"
plan = "sweep"
start_deg = 60.0
end_deg = 45.0
[attitude_error]
mode = "uniform"
bound_deg = 1.0
[lrf]
noise_mm = 5.0
"""


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    """The same short scenario run twice with one seed and once with another."""
    scn = loads_scenario(SHORT)
    out = [run(scn, tmp_path_factory.mktemp(f"run{i}")) for i in range(2)]
    out.append(run(scn.with_overrides(seed=6), tmp_path_factory.mktemp("other")))
    return out


def _judged(metrics: dict) -> dict:
    """The metrics that depend on the simulation only (not on wall time)."""
    return {k: v for k, v in metrics.items() if not k.startswith(("wall", "real_time"))}


def test_same_seed_same_numbers(short_runs):
    first, second, _ = short_runs
    assert _judged(first["metrics"]) == _judged(second["metrics"])


def test_other_seed_other_numbers(short_runs):
    first, _, other = short_runs
    assert first["metrics"]["compensated_mesh_error_mm"] != other["metrics"]["compensated_mesh_error_mm"]


def test_short_run_loses_no_line_and_compensation_helps(short_runs):
    m = short_runs[0]["metrics"]
    assert m["lines_lost"] == 0
    assert m["moving_lines"] == m["lines_expected"] >= 39  # 2 s of 50 ms rotations
    assert m["compensated_mesh_error_mm"] < m["uncompensated_mesh_error_mm"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ramp_pitch", "three_wheel_roll"])
def test_paper_experiments_pass_in_direct_mode(name, tmp_path):
    code = main(["run", name, "--mode", "direct", "--out", str(tmp_path)])
    result = json.loads((tmp_path / "result.json").read_text())
    assert code == 0, result["criteria"]
    assert result["passed"] and result["mode"] == "direct"
    assert result["metrics"]["compensated_mesh_error_mm"] <= 25.0


def test_flat_standing_is_exact(tmp_path):
    scn = load_scenario("flat_standing")
    m = run(scn, tmp_path)["metrics"]
    assert m["compensated_mesh_error_mm"] < 2.0
    assert m["compensated_truth_error_mm"] < 1.0
