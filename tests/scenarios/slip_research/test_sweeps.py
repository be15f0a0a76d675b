"""The no-slip false-alarm campaign, small (the full 10 x 60 s: benchmarks/slip/bench_slip_campaign.py)."""

from __future__ import annotations

import pytest

from estimator.errors import ConfigError
from scenarios.slip_research.sweeps import (
    _passing,
    _spread,
    no_slip_campaign,
    no_slip_scenario,
    slip_ramp_sweep,
)


def test_no_slip_scenario_has_no_slip_and_its_own_terrain():
    a, b = no_slip_scenario(100, 60.0), no_slip_scenario(101, 60.0)
    assert a.slip.profile == () and a.duration_s == 60.0 and a.mode == "direct"
    assert a.seed_for("terrain") != b.seed_for("terrain")


@pytest.mark.slow
def test_no_alarm_without_slip_on_two_random_terrains():
    """No alarm and a filtered slip below caution on two 60 s no-slip drives (seeds 100, 101)."""
    result = no_slip_campaign(runs=2, duration_s=60.0, seed0=100)
    assert all(r["lines"] >= 1190 for r in result["per_run"])
    assert result["false_alarms"] == 0, result["per_run"]
    assert all(r["max_slip_after_settle"] < 0.3 for r in result["per_run"]), result["per_run"]


def test_sweep_counts_passing_seeds_and_spread():
    per_seed = [{"passed": {"slip_rmse": True, "stuck_delay_s": True}},
                {"passed": {"slip_rmse": False, "stuck_delay_s": True}}]
    assert _passing(per_seed) == {"slip_rmse": 1, "stuck_delay_s": 2, "all": 1}
    assert _spread([0.2, -1.5, 0.4]) == {"median": 0.2, "worst": -1.5}


@pytest.mark.slow
def test_slip_ramp_sweep_judges_each_seed_by_the_scenario_criteria():
    res = slip_ramp_sweep([3])
    (row,) = res["per_seed"]
    from scenarios.format.loader import load_scenario

    assert set(row["passed"]) == {c.metric for c in load_scenario("slip_ramp").criteria} >= {"lines_lost"}
    assert row["passed"]["slip_rmse"] == (row["slip_rmse"] <= 0.05)
    assert row["passed"]["lines_lost"] == (row["lines_lost"] == 0)
    assert res["passing"]["all"] == int(all(row["passed"].values()))
    assert res["summary"]["slip_rmse"] == {"median": row["slip_rmse"], "worst": row["slip_rmse"]}


def test_a_metric_the_run_did_not_produce_fails_its_criterion_in_the_sweep(monkeypatch):
    import scenarios.runners.direct as direct

    metrics = {"slip_rmse": 0.01, "warning_delay_s": 0.1, "stuck_delay_s": 0.1, "false_alarms": 0,
               "alarm_clear_delay_s": 0.1, "travel_rmse_mm": 5.0, "compensated_truth_error_mm": 3.0,
               "warning_delay_m": 0.02, "oracle_warning_delay_m": 0.03, "stuck_delay_m": 0.02,
               "oracle_stuck_delay_m": 0.03, "false_warnings": 0, "false_stuck": 0}
    # no lines_lost
    monkeypatch.setattr(direct, "run", lambda scn, out: {"metrics": metrics, "outputs": {}})
    (row,) = slip_ramp_sweep([3])["per_seed"]
    assert row["passed"]["lines_lost"] is False and row["lines_lost"] is None
    assert all(ok for name, ok in row["passed"].items() if name != "lines_lost")


@pytest.mark.parametrize("seeds", [[], [3.5], [True]])
def test_sweep_refuses_bad_seed_lists(seeds):
    with pytest.raises(ConfigError, match="non-empty list of integers"):
        slip_ramp_sweep(seeds)


def test_a_metric_with_two_criteria_passes_in_the_sweep_only_when_both_pass(monkeypatch):
    """slip_ramp bounds each alarm delay twice (within a multiple of the oracle's, no more than 10 mm early):
    a warning 20 mm early fails the second bound, a stuck alarm 100 mm late (the oracle's 30 mm) the first,
    and the sweep says each failed (it kept the last criterion's verdict alone)."""
    import scenarios.runners.direct as direct

    metrics = {"slip_rmse": 0.01, "stuck_delay_s": 0.1, "alarm_clear_delay_s": 0.1, "lines_lost": 0,
               "compensated_truth_error_mm": 3.0, "warning_delay_m": -0.02, "oracle_warning_delay_m": 0.03,
               "stuck_delay_m": 0.1, "oracle_stuck_delay_m": 0.03, "false_warnings": 0, "false_stuck": 0}
    monkeypatch.setattr(direct, "run", lambda scn, out: {"metrics": metrics, "outputs": {}})
    (row,) = slip_ramp_sweep([3])["per_seed"]
    assert row["passed"]["warning_delay_m"] is False
    assert row["passed"]["stuck_delay_m"] is False
    assert row["passed"]["slip_rmse"] is True
