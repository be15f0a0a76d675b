"""Scenario files: the library loads; bad input is refused naming the file, the key and what is allowed."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from estimator.errors import ConfigError
from scenarios.format.loader import ScenarioFileError, load_scenario, loads_scenario
from scenarios.format.schema import (
    EstimatorConfig,
    RoverConfig,
    Scenario,
    SlipConfig,
    TerrainConfig,
    TiltConfig,
)
from scenarios.registry import list_scenarios, scenario_names

MINIMAL = """
[scenario]
name = "mini"
duration_s = 5
"""


def write(tmp_path: Path, body: str, name: str = "case.toml") -> Path:
    """A scenario file in tmp_path: the minimal [scenario] table plus ``body``."""
    path = tmp_path / name
    path.write_text(MINIMAL + textwrap.dedent(body), encoding="utf-8")
    return path


def refused(tmp_path: Path, body: str) -> ScenarioFileError:
    """Load a bad file; return the error (which must name the file)."""
    path = write(tmp_path, body)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, ScenarioFileError)
    return info.value


def test_library_scenarios_load_and_are_named_after_their_files():
    names = scenario_names()
    assert {"ramp_pitch", "three_wheel_roll", "flat_standing"} <= set(names)
    for name in names:
        scenario = load_scenario(name)
        assert scenario.name == name
        assert scenario.criteria, name
        assert list_scenarios()[name] == scenario.description != ""


def test_ramp_pitch_is_experiment_one():
    s = load_scenario("ramp_pitch")
    assert (s.terrain.kind, s.rover.build, s.rover.speed_m_s) == ("exp1_ramp", "four_wheel", 0.02)
    assert (s.tilt.start_deg, s.tilt.end_deg, s.tilt.rate_deg_s, s.tilt.sweep_s) == (90, 20, 7, 10)
    error = s.attitude_error
    assert (error.mode, error.bound_deg, error.axes) == ("uniform", 1, "both")
    by_metric = {c.metric: c for c in s.criteria}
    compensated = by_metric["compensated_mesh_error_mm"]
    assert (compensated.op, compensated.value) == ("<=", 25)
    assert by_metric["pitch_min_deg"].value[0] <= 9.5 <= by_metric["pitch_min_deg"].value[1]
    assert by_metric["pitch_max_deg"].value[0] <= 11.0 <= by_metric["pitch_max_deg"].value[1]


def test_minimal_file_gets_every_default(tmp_path):
    s = load_scenario(write(tmp_path, ""))
    assert (s.name, s.duration_s, s.seed, s.mode) == ("mini", 5.0, 0, "hil")
    assert s.terrain == TerrainConfig() and s.rover.speed_m_s == 0.02 and s.tilt.plan == "sweep"
    assert s.attitude_error.mode == "none" and s.disturbance.kind == "none" and s.criteria == ()
    assert isinstance(s.duration_s, float) and isinstance(s.rover.speed_m_s, float)
    assert s.estimator == EstimatorConfig() and s.estimator.average_standing is True
    est = s.estimator
    assert (est.average_attitude, est.odometry, est.slip) == (False, "body_forward", False)
    custom = load_scenario(write(tmp_path, "[estimator]\nodometry = 'horizontal'\neq4_lines = 5\n"))
    assert (custom.estimator.odometry, custom.estimator.eq4_lines) == ("horizontal", 5)


def test_unknown_top_level_table_lists_the_valid_tables(tmp_path):
    err = refused(tmp_path, "[rovr]\nspeed_m_s = 0.01\n")
    assert err.problems[0][0] == "rovr"
    assert "valid tables: scenario, terrain, rover, tilt" in str(err)


def test_unknown_nested_key_lists_the_valid_keys(tmp_path):
    err = refused(tmp_path, "[rover]\nsped_m_s = 0.01\n")
    assert "rover.sped_m_s" in str(err)
    assert "valid keys: build, speed_m_s" in str(err)


def test_unknown_key_in_scenario_table_and_in_a_criterion(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[scenario]\nname = "x"\nduration_s = 1\ncolour = "red"\n'
                    '[[criteria]]\nmetric = "lines_lost"\nvalue = 1\nunit = "mm"\n', encoding="utf-8")
    with pytest.raises(ScenarioFileError) as info:
        load_scenario(path)
    keys = [key for key, _ in info.value.problems]
    assert keys == ["scenario.colour", "criteria[0].unit"]
    assert "valid keys: metric, op, value, text" in str(info.value)


@pytest.mark.parametrize(("body", "key", "expect"), [
    ('[rover]\nspeed_m_s = "fast"\n', "rover.speed_m_s", "expected a number, got string 'fast'"),
    ("[rover]\nspeed_m_s = true\n", "rover.speed_m_s", "expected a number, got boolean"),
    ("[terrain]\nseed = 1.5\n", "terrain.seed", "expected an integer, got float 1.5"),
    ('[attitude_error]\nper_line = 1\n', "attitude_error.per_line", "expected a boolean"),
    ("[attitude_error]\nbias_deg = [1, 2]\n", "attitude_error.bias_deg", "[roll, pitch, yaw]"),
    ('[terrain]\nkind = "undulating"\n[terrain.params]\nn_rocks = "many"\n', "terrain.params.n_rocks",
     "expected an integer, got string 'many'"),
    ('[estimator]\naverage_standing = "false"\n', "estimator.average_standing",
     "expected a boolean (true or false), got string 'false'"),
    ('[estimator]\naverage_attitude = "yes"\n', "estimator.average_attitude", "expected a boolean"),
    ('[estimator]\nrefine_attitude = 1\n', "estimator.refine_attitude", "expected a boolean"),
    ('[estimator]\nattitude_sigma_deg = 0\n', "estimator.attitude_sigma_deg",
     "0 is out of range; allowed 0 < value <= 10"),
])
def test_wrong_type_names_key_and_expected_type(tmp_path, body, key, expect):
    err = refused(tmp_path, body)
    assert [k for k, _ in err.problems] == [key]
    assert expect in str(err)


@pytest.mark.parametrize(("body", "key", "allowed"), [
    ("[rover]\nspeed_m_s = 0.06\n", "rover.speed_m_s", "0 <= value <= 0.05"),
    ("[tilt]\nrate_deg_s = 0\n", "tilt.rate_deg_s", "0 < value <= 7"),
    ("[tilt]\nrate_deg_s = 7.5\n", "tilt.rate_deg_s", "0 < value <= 7"),
    ("[tilt]\nstart_deg = 95\n", "tilt.start_deg", "20 <= value <= 90"),
    ("[slip]\nprofile = [[0, 0], [1, 1.5]]\n", "slip.profile", "0 <= s <= 1"),
    ("[terrain]\nseed = -1\n", "terrain.seed", "0 <= value"),
])
def test_out_of_range_names_key_value_and_range(tmp_path, body, key, allowed):
    err = refused(tmp_path, body)
    assert [k for k, _ in err.problems] == [key]
    assert allowed in str(err)


@pytest.mark.parametrize(("body", "key", "choices"), [
    ('[rover]\nbuild = "six_wheel"\n', "rover.build", "'four_wheel', 'three_wheel'"),
    ('[terrain]\nkind = "moon"\n', "terrain.kind", "'exp1_ramp', 'flat', 'sandbox', 'undulating'"),
    ('[attitude_error]\naxes = "yaw"\n', "attitude_error.axes", "'pitch', 'roll', 'both'"),
    ('[estimator]\nodometry = "gps"\n', "estimator.odometry", "'body_forward', 'horizontal'"),
])
def test_bad_choice_lists_the_choices(tmp_path, body, key, choices):
    err = refused(tmp_path, body)
    assert [k for k, _ in err.problems] == [key]
    assert choices in str(err)


def test_mode_in_scenario_table_is_a_choice(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('[scenario]\nname = "x"\nduration_s = 1\nmode = "real"\n', encoding="utf-8")
    with pytest.raises(ScenarioFileError, match=r"scenario\.mode: 'real' .*'hil', 'direct'"):
        load_scenario(path)


def test_criterion_with_bad_op_or_bad_value(tmp_path):
    err = refused(tmp_path, """
        [[criteria]]
        metric = "lines_lost"
        op = "=<"
        value = 1
        [[criteria]]
        metric = "pitch_min_deg"
        op = "within"
        value = 3
        [[criteria]]
        metric = "pitch_max_deg"
        op = "within"
        value = [5, 1]
        [[criteria]]
        metric = "roll_min_deg"
        op = "<"
        value = [1, 2]
    """)
    keys = [k for k, _ in err.problems]
    assert keys == ["criteria[0].op", "criteria[1].value", "criteria[2].value", "criteria[3].value"]
    assert "allowed: '<', '<=', '>', '>=', '==', 'within'" in str(err)
    assert "lo <= hi" in str(err)


def test_slip_profile_with_decreasing_time_is_refused(tmp_path):
    err = refused(tmp_path, "[slip]\nprofile = [[0, 0], [5, 0.5], [3, 0.6]]\n")
    assert err.problems[0][0] == "slip.profile"
    assert "entry 2" in str(err) and "must increase" in str(err)


def test_cross_field_rules(tmp_path):
    err = refused(tmp_path, '[attitude_error]\nmode = "uniform"\n[disturbance]\nkind = "hand"\n'
                            '[tilt]\nstart_deg = 45\nend_deg = 45\n')
    assert sorted(k for k, _ in err.problems) == ["attitude_error.bound_deg", "disturbance.amplitude_n",
                                                   "tilt.end_deg"]


def test_all_problems_of_a_file_are_reported_together(tmp_path):
    err = refused(tmp_path, '[rover]\nbuild = "x"\nspeed_m_s = 9\nwheels = 6\n[lrf]\nnoise_mm = -1\n')
    assert len(err.problems) == 4
    assert str(err).startswith(f"{tmp_path / 'case.toml'}: 4 problems")


def test_missing_scenario_table_and_required_keys(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text('[scenario]\ndescription = "no name"\n', encoding="utf-8")
    with pytest.raises(ScenarioFileError) as info:
        load_scenario(path)
    assert [k for k, _ in info.value.problems] == ["scenario.name", "scenario.duration_s"]
    with pytest.raises(ScenarioFileError, match=r"missing required table \[scenario\]"):
        loads_scenario("[rover]\n")


def test_toml_syntax_error_names_file_and_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('[scenario]\nname = "x"\nduration_s = = 3\n', encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert str(path) in str(info.value) and "line 3" in str(info.value)


def test_unknown_name_lists_known_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="known scenarios: " + ", ".join(scenario_names())):
        load_scenario("ramp_pich")
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nothing.toml")


def test_seed_override_derives_other_seeds_unless_explicit(tmp_path):
    base = load_scenario(write(tmp_path, ""))
    again = load_scenario(write(tmp_path, ""))
    other = load_scenario(write(tmp_path, ""), seed=7)
    assert other.seed == 7 and base.seed == 0
    assert base.seeds() == again.seeds()
    assert all(base.seed_for(k) != other.seed_for(k) for k in base.seeds())
    assert len(set(base.seeds().values())) == len(base.seeds())
    pinned = load_scenario(write(tmp_path, "[terrain]\nseed = 42\n", "pinned.toml"), seed=7)
    assert pinned.seed_for("terrain") == 42 and pinned.seed_for("lrf") == other.seed_for("lrf")
    assert base.with_overrides(seed=7).seeds() == other.seeds()
    a, b = base.rng("lrf").normal(size=3), again.rng("lrf").normal(size=3)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ConfigError, match=r"--seed: -3"):
        load_scenario(write(tmp_path, ""), seed=-3)


def test_mode_override():
    assert load_scenario("ramp_pitch", mode="direct").mode == "direct"
    with pytest.raises(ConfigError, match="--mode"):
        load_scenario("ramp_pitch", mode="fast")


def test_configs_built_in_code_are_validated_too():
    with pytest.raises(ConfigError, match=r"speed_m_s: 0.5 is out of range"):
        RoverConfig(speed_m_s=0.5)
    with pytest.raises(ConfigError, match="rate_deg_s"):
        TiltConfig(rate_deg_s=-1)
    with pytest.raises(ConfigError, match="rover"):
        Scenario(name="x", duration_s=1.0, rover="fast")  # type: ignore[arg-type]
    assert RoverConfig(speed_m_s=0).speed_m_s == 0.0


def test_slip_profile_interpolates():
    slip = SlipConfig(profile=[[0, 0], [10, 0.5], [20, 1.0]])  # type: ignore[arg-type]
    assert slip.profile == ((0.0, 0.0), (10.0, 0.5), (20.0, 1.0))
    assert slip.at(5.0) == pytest.approx(0.25)
    np.testing.assert_allclose(slip.at(np.array([-1.0, 15.0, 30.0])), [0.0, 0.75, 1.0])
    assert SlipConfig().at(3.0) == 0.0


def test_nod_plan_loads_and_needs_two_angles(tmp_path):
    nod = load_scenario(write(tmp_path, '[tilt]\nplan = "nod"\nstart_deg = 35\nend_deg = 50\n'))
    assert (nod.tilt.plan, nod.tilt.start_deg, nod.tilt.end_deg) == ("nod", 35.0, 50.0)
    assert nod.tilt.sweep_s == pytest.approx(15 / 7)
    err = refused(tmp_path, '[tilt]\nplan = "nod"\nstart_deg = 40\nend_deg = 40\n')
    assert [k for k, _ in err.problems] == ["tilt.end_deg"] and "a nod needs end_deg" in str(err)
    err = refused(tmp_path, '[tilt]\nplan = "wobble"\n')
    assert [k for k, _ in err.problems] == ["tilt.plan"] and "'sweep', 'hold', 'nod'" in str(err)
    with pytest.raises(ConfigError, match="end_deg"):
        TiltConfig(plan="nod", start_deg=30.0, end_deg=30.0)


@pytest.mark.parametrize(("body", "key", "expect"), [
    ('[terrain.params]\nheight = 0.2\n', "terrain.params.height",
     "unknown key; valid keys: resolution_m, extent_m"),
    ('[terrain]\nkind = "undulating"\n[terrain.params]\nmax_slope_deg = 45\n', "terrain.params.max_slope_deg",
     "45 is out of range; allowed 0 <= value <= 30"),
    ('[terrain]\nkind = "sandbox"\n[terrain.params]\nrock_height_m = [0.1, 0.2]\n',
     "terrain.params.rock_height_m", "valid keys: resolution_m, extent_m, roughness_m"),
    ('[terrain]\nkind = "undulating"\n[terrain.params]\nrock_radius_m = [0.3, 0.1]\n',
     "terrain.params.rock_radius_m", "expected min <= max"),
    ('[terrain]\nkind = "exp1_ramp"\n[terrain.params]\nstart_pitch_deg = 12\nend_pitch_deg = 10\n',
     "terrain.params.end_pitch_deg", "must be >= start_pitch_deg"),
    ('[terrain.params]\nextent_m = [1, 0, 0, 1]\n', "terrain.params.extent_m", "x_min < x_max"),
])
def test_terrain_params_are_checked_by_the_kind_declarations(tmp_path, body, key, expect):
    err = refused(tmp_path, body)
    assert [k for k, _ in err.problems] == [key]
    assert expect in str(err)


def test_terrain_params_check_matches_the_generator():
    from bench.terrain.heightfield import make_terrain, terrain_kinds

    for kind in terrain_kinds():
        with pytest.raises(ConfigError, match="unknown key"):
            make_terrain(kind, 0, wobble=1.0)
    with pytest.raises(ConfigError, match=r"n_rocks: expected an integer, got float 6.5"):
        make_terrain("undulating", 0, n_rocks=6.5)
    ok = loads_scenario(MINIMAL + '[terrain]\nkind = "undulating"\n[terrain.params]\nn_rocks = 2\n')
    assert dict(ok.terrain.params) == {"n_rocks": 2}


def test_unknown_or_unavailable_metric_is_refused_at_load_time(tmp_path):
    err = refused(tmp_path, '[[criteria]]\nmetric = "slip_rsme"\nvalue = 0.05\n')
    assert [k for k, _ in err.problems] == ["criteria[0].metric"]
    assert "'slip_rsme' is not a valid choice" in str(err) and "'slip_rmse'" in str(err)
    err = refused(tmp_path, '[[criteria]]\nmetric = "slip_rmse"\nvalue = 0.05\n')
    assert "produced only with [estimator] slip = true" in str(err)
    direct = tmp_path / "d.toml"
    direct.write_text('[scenario]\nname = "d"\nduration_s = 1\nmode = "direct"\n'
                      '[[criteria]]\nmetric = "max_lag_s"\nvalue = 1\n', encoding="utf-8")
    with pytest.raises(ScenarioFileError, match=r"criteria\[0\]\.metric: 'max_lag_s' is produced only with "
                                                r'mode = "hil"'):
        load_scenario(direct)
    assert load_scenario(direct, mode="hil").criteria[0].metric == "max_lag_s"


def test_unknown_estimator_key_is_refused(tmp_path):
    err = refused(tmp_path, "[estimator]\naverage_atitude = true\nmatcher = 'M3'\n")
    assert [k for k, _ in err.problems] == ["estimator.average_atitude", "estimator.matcher"]
    assert "valid keys: average_attitude, odometry" in str(err) and "'dense'" in str(err)


def test_a_relative_criterions_other_metric_must_exist_for_the_scenario(tmp_path):
    """``of`` names a metric too: unknown or unavailable, it is refused at load time, as ``metric``."""
    err = refused(tmp_path, '[[criteria]]\nmetric = "lines_lost"\nvalue = 1\nof = "oracle_stuck_delay"\n')
    assert [k for k, _ in err.problems] == ["criteria[0].of"] and "not a valid choice" in str(err)
    err = refused(tmp_path, '[[criteria]]\nmetric = "lines_lost"\nvalue = 1\nof = "oracle_stuck_delay_m"\n')
    assert [k for k, _ in err.problems] == ["criteria[0].of"]
    assert "'oracle_stuck_delay_m' is produced only with [estimator] slip = true" in str(err)
