"""Campaign files: strict checks before anything runs, the runs they expand to, keys, rows and the summary."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pandas as pd
import pytest

from scenarios.campaigns.execute import criteria_columns, run_one
from scenarios.campaigns.params import known_parameters, run_key
from scenarios.campaigns.plan import expand
from scenarios.campaigns.spec import CampaignFileError, load_campaign
from scenarios.campaigns.store import RunStore
from scenarios.campaigns.summary import summarise
from scenarios.format.loader import load_scenario
from tests.processes import script

ROVER_BENCH = script("rover-bench")
HEAD = '[campaign]\nname = "t"\nscenario = "slip_ramp"\nseeds = [1, 2]\n'


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text, encoding="utf-8")
    return path


def problems(tmp_path: Path, text: str) -> str:
    with pytest.raises(CampaignFileError) as exc:
        load_campaign(write(tmp_path, text))
    return str(exc.value)


def test_unknown_parameter_is_named_with_the_known_ones(tmp_path):
    msg = problems(tmp_path, HEAD + '[grid]\n"drive.speed_m_s" = [0.01, 0.02]\n')
    assert "grid.drive.speed_m_s" in msg and "unknown parameter 'drive.speed_m_s'" in msg
    assert "rover.speed_m_s" in msg and "slip.profile" in msg and "attitude_error.bound_deg" in msg
    assert "estimator.matcher" in msg and "terrain.params.n_rocks" in msg
    assert "nothing was run" in msg and str(tmp_path / "c.toml") in msg


def test_every_problem_is_reported_together(tmp_path):
    text = ('[campaign]\nname = "t"\nscenario = "slip_ramp"\nseeds = [1, 1]\ncolour = 3\n'
            '[set]\n"scenario.seed" = 4\n[grid]\n"rover.speed_m_s" = [0.02, 0.09]\n'
            '[random]\n"lrf.noise_mm" = {normal = [1, 2]}\n')
    msg = problems(tmp_path, text)
    assert "campaign.colour: unknown key" in msg
    assert "campaign.seeds" in msg and "repeat" in msg
    assert "set.scenario.seed" in msg and "[campaign] seeds" in msg
    assert "random.lrf.noise_mm" in msg and "uniform" in msg
    assert "grid.rover.speed_m_s" in msg and "0.09" in msg


def test_a_bad_value_names_the_grid_entry_and_what_is_allowed(tmp_path):
    msg = problems(tmp_path, HEAD + '[grid]\n"rover.speed_m_s" = [0.02, 0.09]\n')
    assert "grid.rover.speed_m_s" in msg and "0.09" in msg and "<= 0.05" in msg
    msg = problems(tmp_path, HEAD + '[grid.h]\nbad = {"slip.profile" = [[0.0, 0.0], [5.0, 1.5]]}\n')
    assert "grid.h.bad" in msg and "0 <= s <= 1" in msg
    msg = problems(tmp_path, HEAD + '[grid]\n"terrain.params.n_bumps" = [1.0]\n')
    assert "unknown parameter 'terrain.params.n_bumps'" in msg and "terrain.params.max_slope_deg" in msg


def test_a_missing_base_scenario_is_refused(tmp_path):
    msg = problems(tmp_path, '[campaign]\nname = "t"\nscenario = "no_such_scenario"\n')
    assert "campaign.scenario" in msg and "slip_ramp" in msg


def test_cli_exits_2_on_a_bad_file_and_runs_nothing(tmp_path):
    path = write(tmp_path, HEAD + '[grid]\n"slip.profle" = [[]]\n')
    proc = subprocess.run([ROVER_BENCH, "campaign", str(path), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "slip.profle" in proc.stderr and "slip.profile" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_sweep_of_the_ideal_noise_on_the_datasheet_sensor_is_refused_naming_the_fix(tmp_path):
    """slip_ramp's LRF is the datasheet one (the default), which does not read lrf.noise_mm."""
    for table in ('[grid]\n"lrf.noise_mm" = [1.0, 5.0]\n',
                  '[random]\n"lrf.noise_mm" = {uniform = [1.0, 5.0]}\n'):
        msg = problems(tmp_path, HEAD + table)
        assert "lrf.noise_mm is the ideal LRF preset's sigma" in msg and '"lrf.preset" = "ideal"' in msg, msg
    chosen = {'[set]\n"lrf.preset" = "ideal"\n[grid]\n"lrf.noise_mm" = [1.0, 5.0]\n': 2 * 2,
              '[grid]\n"lrf.preset" = ["ideal", "datasheet"]\n"lrf.noise_mm" = [1.0, 5.0]\n': 2 * 2 * 2}
    for text, runs in chosen.items():                # 2 seeds x the grid
        assert len(expand(load_campaign(write(tmp_path, HEAD + text)))) == runs


def test_grid_random_and_seeds_expand_in_a_fixed_order(tmp_path):
    text = (HEAD + 'samples = 3\nsample_seed = 7\n[set]\n"scenario.duration_s" = 1.0\n'
            '"lrf.preset" = "ideal"\n'
            '[grid]\n"rover.speed_m_s" = [0.01, 0.02]\n'
            '[grid.att]\nnone = {"attitude_error.mode" = "none"}\n'
            'pm2 = {"attitude_error.mode" = "uniform", "attitude_error.bound_deg" = 2.0}\n'
            '[random]\n"lrf.noise_mm" = {uniform = [1.0, 5.0]}\n')
    camp = load_campaign(write(tmp_path, text))
    runs = expand(camp)
    assert len(runs) == 2 * 2 * 3 * 2 and len({r.key for r in runs}) == len(runs)
    assert [r.seed for r in runs[:2]] == [1, 2]
    assert runs[0].labels["rover.speed_m_s"] == 0.01 and runs[-1].labels["att"] == "pm2"
    assert runs[-1].data["attitude_error"]["bound_deg"] == 2.0
    noise = sorted({r.labels["lrf.noise_mm"] for r in runs})
    assert len(noise) == 3 and all(1.0 <= v <= 5.0 for v in noise)
    again = expand(load_campaign(write(tmp_path, text)))
    assert [r.key for r in again] == [r.key for r in runs]  # stable, seeded


def test_the_key_is_a_hash_of_the_whole_run():
    base = {"scenario": {"seed": 1}, "rover": {"speed_m_s": 0.02}}
    assert run_key(base) == run_key({"rover": {"speed_m_s": 0.02}, "scenario": {"seed": 1}})
    assert run_key(base) != run_key({"scenario": {"seed": 1}, "rover": {"speed_m_s": 0.01}})


def test_known_parameters_come_from_the_format():
    known = known_parameters({"estimator": {"refine": True}})
    assert {"rover.speed_m_s", "tilt.plan", "lrf.noise_mm", "estimator.refine_attitude",
            "estimator.matcher", "terrain.params.n_rocks", "terrain.params.travel_m"} <= set(known)
    assert "scenario.seed" not in known and "estimator.refine" not in known  # [estimator] keys are declared


def test_a_run_that_raises_is_an_error_row_with_its_traceback():
    scn = load_scenario("slip_ramp")
    data = {"scenario": {"name": "x", "duration_s": 1.0}, "terrain": {"kind": "undulating",
            "params": {"max_slope_deg": 45.0}}}
    row = run_one("k", data, scn.source)
    assert row["status"] == "error" and row["passed"] is False and row["key"] == "k"
    assert "max_slope_deg" in row["error"] and "Traceback" in row["traceback"]


def test_criteria_columns_keep_a_second_criterion_on_one_metric():
    class R:
        def __init__(self, metric, passed):
            self.metric, self.passed = metric, passed
    cols = criteria_columns([R("a", True), R("a", False), R("b", True)])
    assert cols == {"ok.a": True, "ok.a.2": False, "ok.b": True}


def test_summary_per_value_counts_errors_as_not_passed():
    table = pd.DataFrame({"run": range(4), "seed": [1, 2, 1, 2], "v": ["a", "a", "b", "b"],
                          "status": ["pass", "fail", "error", "pass"], "passed": [True, False, False, True],
                          "slip_rmse": [0.01, 0.03, float("nan"), float("inf")],
                          "ok.slip_rmse": [True, False, None, True]})
    s = summarise(table, ["v"]).set_index(["parameter", "value"])
    assert s.loc[("all", "all"), "runs"] == 4 and s.loc[("all", "all"), "pass_rate"] == 0.5
    assert s.loc[("v", "b"), "errors"] == 1 and s.loc[("v", "b"), "pass_rate.slip_rmse"] == 0.5
    assert s.loc[("v", "a"), "slip_rmse.mean"] == pytest.approx(0.02)
    assert s.loc[("v", "b"), "slip_rmse.finite"] == 0


def test_parts_are_written_whole_and_once(tmp_path):
    store = RunStore(tmp_path)
    store.write({"key": "abc", "status": "pass", "passed": True, "x": 1.0})
    store.write({"key": "abc", "status": "pass", "passed": True, "x": 1.0})
    assert store.done() == {"abc"} and not list(store.parts.glob(".part-*"))


def test_an_array_of_scenarios_is_an_axis(tmp_path):
    text = ('[campaign]\nname = "t"\nscenario = ["slip_ramp", "ramp_pitch"]\nseeds = [5]\n'
            '[grid]\n"attitude_error.bound_deg" = [1.0, 2.0]\n')
    runs = expand(load_campaign(write(tmp_path, text)))
    assert [(r.labels["scenario"], r.labels["attitude_error.bound_deg"]) for r in runs] == [
        ("slip_ramp", 1.0), ("slip_ramp", 2.0), ("ramp_pitch", 1.0), ("ramp_pitch", 2.0)]
    assert runs[2].data["scenario"]["name"] == "ramp_pitch" and runs[2].data["scenario"]["seed"] == 5
    msg = problems(tmp_path, text.replace('"ramp_pitch"]', '"ramp_pitch", "nope"]'))
    assert "campaign.scenario" in msg and "'nope'" in msg


@pytest.mark.parametrize("name", ["slip_histories", "attitude_refinement", "fig15"])
def test_the_library_campaigns_are_valid(name):
    path = Path(__file__).parents[3] / "scenarios" / "campaigns" / "library" / f"{name}.toml"
    runs = expand(load_campaign(path))  # every run's scenario is checked by load_campaign
    assert len({r.key for r in runs}) == len(runs) > 0
    assert all(r.data["scenario"]["mode"] == "direct" for r in runs)


def test_line_travel_measures_every_moving_line():
    scn = load_scenario("slip_ramp")
    data = {"scenario": {"name": "x", "duration_s": 1.0}, "terrain": {"kind": "undulating"},
            "tilt": {"plan": "hold", "start_deg": 50.0}, "lrf": {"noise_mm": 3.0},
            "estimator": {"matcher": "dense"},
            "criteria": [{"metric": "line_within_10mm", "op": ">=", "value": 0.0}]}
    row = run_one("k", data, scn.source, measure="line_travel")
    assert row["status"] == "pass", row.get("traceback")
    assert row["line_count"] == row["moving_lines"] - 1 > 10
    assert 0.0 <= row["line_within_10mm"] <= 1.0 and row["line_rmse_mm"] > 0.0
    assert row["line_median_ms"] > 0.0 and row["ok.line_within_10mm"] is True


def test_only_selects_runs_by_axis_value_and_refuses_an_unknown_axis(tmp_path):
    from estimator.errors import ConfigError
    from scenarios.campaigns.plan import select

    camp = load_campaign(write(tmp_path, HEAD + '[grid]\n"rover.speed_m_s" = [0.01, 0.02]\n'))
    runs = select(camp, expand(camp), {"rover.speed_m_s": ["0.02"], "seed": ["2"]})
    assert [(r.labels["rover.speed_m_s"], r.seed) for r in runs] == [(0.02, 2)]
    with pytest.raises(ConfigError, match=r"axes: seed, rover\.speed_m_s"):
        select(camp, expand(camp), {"speed": ["0.02"]})
    with pytest.raises(ConfigError, match="no run"):
        select(camp, expand(camp), {"seed": ["9"]})
    cmd = [ROVER_BENCH, "campaign", str(tmp_path / "c.toml"), "--only", "sped=1", "--dry-run"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "sped" in proc.stderr and "rover.speed_m_s" in proc.stderr
