"""The direct-mode runner end to end: real PyBullet world, rays, sensor models and the estimator."""

from __future__ import annotations

import pytest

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
preset = "ideal"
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


def test_flat_standing_is_exact(tmp_path):
    scn = load_scenario("flat_standing")
    m = run(scn, tmp_path)["metrics"]
    assert m["compensated_mesh_error_mm"] < 2.0
    assert m["compensated_truth_error_mm"] < 1.0


NOD = """
[scenario]
name = "short_nod"
duration_s = 6.0
seed = 2
mode = "direct"
[terrain]
kind = "flat"
[tilt]
reference = "none"
plan = "nod"
start_deg = 35.0
end_deg = 50.0
"""


def test_direct_mode_plays_the_plan_with_the_onboard_controller():
    """The tilt nods and the wheels drive because the onboard controller commands them, in-process."""
    import numpy as np

    from scenarios.format.onboard import timeline_of_phases
    from scenarios.runners.direct import simulate_run

    run_ = simulate_run(loads_scenario(NOD))
    try:
        phases = run_.onboard["phases"]
        assert run_.onboard["stopped_by"] == "plan" and set(phases) == {"moving"}
        assert run_.onboard["telemetry"] is None, "no telemetry link unless destinations are named"
        t0, t1 = phases["moving"]
        assert t1 - t0 == pytest.approx(6.0, abs=0.03)
        assert t0 > 55.0 / 7.0  # the controller first turned the tilt from 90 to 35 deg at 7 deg/s
        assert run_.bench.timeline == timeline_of_phases(phases)
        lrf = run_.bench.world.truth.channel("lrf")
        moving = (lrf["t"] >= t0) & (lrf["t"] + 0.05 <= t1)
        tilt = np.asarray(lrf["tilt_deg"], dtype=float).reshape(len(lrf["t"]), -1).mean(axis=1)[moving]
        assert tilt.min() == pytest.approx(35.0, abs=0.5) and tilt.max() == pytest.approx(50.0, abs=0.5)
        turns = np.flatnonzero(np.diff(np.sign(np.diff(tilt))) != 0)
        assert len(turns) == 2  # 6 s at 7 deg/s over 15 deg: back at 2.1 s and 4.3 s
        rover = run_.bench.world.truth.channel("rover")
        fwd = np.interp([t0, t1], rover["t"], rover["forward_m"])
        assert abs(fwd[0]) < 0.002 and fwd[1] - fwd[0] == pytest.approx(6.0 * 0.02, rel=0.1)
        assert len(run_.results) >= 115  # 6 s of 50 ms lines, each processed by the onboard pipeline
    finally:
        run_.bench.close()


def test_a_plan_that_does_not_end_is_refused(monkeypatch):
    from estimator.errors import DeviceTimeout
    from scenarios.runners import direct

    monkeypatch.setattr(direct, "PLAN_SLACK_S", -10.0)
    with pytest.raises(DeviceTimeout, match=r"onboard plan had not ended at t=.*phase 'to_start'"):
        direct.simulate_run(loads_scenario(NOD))


def test_in_process_lrf_serves_whole_lines_only():
    from estimator.errors import ConfigError
    from scenarios.runners.in_process import InProcessLrf

    with pytest.raises(ConfigError, match=r"\(100, 660, 1\).*only the full line \(0, 760, 1\)"):
        InProcessLrf().start_stream(100, 660, 1)


@pytest.mark.parametrize("average", [True, False])
def test_the_scenarios_average_standing_reaches_the_onboard_travel_stage(average):
    from estimator.constants import WHEEL_NAMES
    from estimator.onboard.slip_stage import travel_config
    from scenarios.runners.direct import onboard_config

    scn = loads_scenario(SHORT + f"[estimator]\nslip = true\naverage_standing = {str(average).lower()}\n")
    cfg = onboard_config(scn, WHEEL_NAMES)
    assert cfg.estimator.average_standing is average and travel_config(cfg).average_standing is average
