"""One seed, one set of draws: two HIL runs of a short scenario and a direct run give every line they
share the same attitude error (direct mode's through the AMU's wire codec too), however the onboard's
start-up and the threads interleave.

The rover stands on flat ground (its true attitude is level), so a line's paired attitude is its error
alone: the keyed draw of its per-line slot (bench/draws.py), counted from the draws' origin line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bench.hil.backends import DRAWS_ORIGIN_LINES
from bench.sensors.lrf import LrfModelConfig
from estimator.onboard.results import load_line_results
from scenarios.format.loader import load_scenario
from scenarios.runners.direct import simulate_run
from scenarios.runners.hil import run as run_hil
from tests.pace import HIL_SPEED, pace_note

pytestmark = [pytest.mark.paced, pytest.mark.slow]

SCENARIO = """
[scenario]
name = "one_seed"
duration_s = 3
mode = "hil"
seed = 11

[terrain]
kind = "flat"

[rover]
speed_m_s = 0.0

[tilt]
reference = "none"
plan = "hold"
start_deg = 40

[attitude_error]
mode = "uniform"
bound_deg = 1.0
axes = "both"
per_line = true

[lrf]
noise_mm = 3.0

[[criteria]]
metric = "lines_lost"
op = "=="
value = 0
"""
LRF = LrfModelConfig()


def origin_s(first_command_s: float) -> float:
    """The draws' origin line of a HIL run (LrfModel.reseed): the next line not yet cast at the onboard's
    first command, rounded up to a multiple of DRAWS_ORIGIN_LINES."""
    n = math.ceil((first_command_s - LRF.last_step_offset_s) / LRF.rotation_s)
    while n * LRF.rotation_s + LRF.last_step_offset_s <= first_command_s + 1e-9:
        n += 1
    return (n + (-n) % DRAWS_ORIGIN_LINES) * LRF.rotation_s


def errors(lines: list, t0_s: float) -> dict[int, tuple[float, float]]:
    """Line number from the origin -> its paired (roll, pitch) in rad (the error: the truth is level)."""
    return {round((line.t_s - t0_s) / LRF.rotation_s): (line.attitude.roll, line.attitude.pitch)
            for line in lines}


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("one_seed") / "one_seed.toml"
    path.write_text(SCENARIO, encoding="utf-8")
    return load_scenario(path)


def hil_errors(scn, out: Path) -> dict[int, tuple[float, float]]:
    metrics = run_hil(scn, out, speed=HIL_SPEED)["metrics"]
    assert metrics["lines_lost"] == 0, pace_note(metrics)
    lines = load_line_results(out / "onboard", "moving")
    assert len(lines) >= 20, pace_note(metrics)
    return errors(lines, origin_s(metrics["faults_origin_s"]))


def test_two_hil_runs_and_a_direct_run_give_each_shared_line_the_same_error(scenario, tmp_path):
    first = hil_errors(scenario, tmp_path / "a")
    second = hil_errors(scenario, tmp_path / "b")
    direct_run = simulate_run(scenario.with_overrides(mode="direct"))
    try:
        direct = errors(direct_run.output.lines["moving"], 0.0)
    finally:
        direct_run.bench.close()
    # the same draws on the same wire, exactly: direct mode's samples pass the AMU's codec too (1/128 deg)
    for other, atol in ((second, 1e-12), (direct, 1e-12)):
        shared = sorted(set(first) & set(other))
        assert len(shared) >= 20, (sorted(first), sorted(other))
        np.testing.assert_allclose([first[k] for k in shared], [other[k] for k in shared], rtol=0, atol=atol)
    values = np.array(list(first.values()))
    assert np.all(np.abs(values) <= math.radians(1.0) + 1e-9)
    assert len(np.unique(np.round(values[:, 0], 12))) >= 10  # one draw per line, not one per run
