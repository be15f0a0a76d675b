"""Suite files: every problem named with its key before anything runs; includes, names and seeds."""

from __future__ import annotations

from pathlib import Path

import pytest

from estimator.errors import ConfigError
from scenarios.suite.plan import child_args, plan_runs
from scenarios.suite.spec import find_suite, load_suite, suite_names

FLAT = """
[scenario]
name = "{name}"
duration_s = 2.0
mode = "direct"
"""


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_installed_suites_ci_and_faults():
    assert {"ci", "faults"} <= set(suite_names())
    ci = load_suite("ci")
    runs = plan_runs(ci.entries)
    assert [r.name for r in runs] == ["ramp_pitch", "three_wheel_roll", "slip_ramp"]
    assert {r.scenario.mode for r in runs} == {"hil"}
    assert find_suite("faults").name == "faults.toml"


def test_unknown_suite_lists_the_installed_ones():
    with pytest.raises(ConfigError, match=r"installed suites: .*ci"):
        find_suite("nightly")


def test_every_problem_of_the_file_is_named(tmp_path):
    path = write(tmp_path / "s.toml", """
colour = 1
[suite]
nam = "x"
[[runs]]
seeds = [1, 1]
mode = "fast"
name = "a b"
set = 3
""")
    with pytest.raises(ConfigError) as caught:
        load_suite(str(path))
    text = str(caught.value)
    for said in ("colour: unknown table", "suite.nam: unknown key", "suite.name: missing",
                 "runs[0].scenario", "runs[0].seeds: [1, 1]: seeds repeat", "runs[0].mode: 'fast'",
                 "runs[0].name: 'a b' is not allowed", "runs[0].set: expected a table"):
        assert said in text, said


def test_include_globs_relative_to_the_file_and_skip_bases(tmp_path):
    write(tmp_path / "library" / "faults" / "b.toml", FLAT.format(name="fault_b"))
    write(tmp_path / "library" / "faults" / "a.toml", FLAT.format(name="fault_a"))
    write(tmp_path / "library" / "faults" / "base.toml", "base = true\n" + FLAT.format(name="base"))
    path = write(tmp_path / "suites" / "faults.toml",
                 '[suite]\nname = "f"\ninclude = ["../library/faults/*.toml"]\n')
    runs = plan_runs(load_suite(str(path)).entries)
    assert [r.name for r in runs] == ["fault_a", "fault_b"]


def test_an_include_that_matches_nothing_is_bad_input(tmp_path):
    path = write(tmp_path / "suites" / "f.toml", '[suite]\nname = "f"\ninclude = ["../nothing/*.toml"]\n')
    with pytest.raises(ConfigError, match=r"suite.include\[0\]: '../nothing/\*.toml' matches no scenario"):
        load_suite(str(path))


def test_a_suite_without_runs_is_bad_input(tmp_path):
    with pytest.raises(ConfigError, match="the suite has no run"):
        load_suite(str(write(tmp_path / "s.toml", '[suite]\nname = "empty"\n')))


def test_seeds_names_paths_and_overrides(tmp_path):
    write(tmp_path / "mine.toml", FLAT.format(name="mine"))
    path = write(tmp_path / "s.toml", """
[suite]
name = "s"
[[runs]]
scenario = "flat_standing"
seeds = [4, 5]
set = { tilt.plan = "hold", "rover.speed_m_s" = 0.01 }
[[runs]]
scenario = "mine.toml"
mode = "hil"
[[runs]]
scenario = "mine.toml"
""")
    runs = plan_runs(load_suite(str(path)).entries, sets=[("rover.speed_m_s", 0.03)])
    assert [r.name for r in runs] == ["flat_standing-seed4", "flat_standing-seed5", "mine", "mine-2"]
    assert runs[0].scenario.tilt.plan == "hold" and runs[0].scenario.rover.speed_m_s == 0.03
    assert runs[2].scenario.mode == "hil" and runs[3].scenario.mode == "direct"
    assert runs[2].scenario_ref == str((tmp_path / "mine.toml").resolve())
    args = child_args(runs[0], tmp_path / "out", {"--speed": 1.0, "--attitude": None})
    assert args[:6] == ["run", "flat_standing", "--out", str(tmp_path / "out"), "--seed", "4"]
    assert "tilt.plan=\"hold\"" in args and "rover.speed_m_s=0.03" in args and "--attitude" not in args


def test_runs_of_a_suite_are_all_checked_before_any_starts(tmp_path):
    write(tmp_path / "child.toml", 'extends = "no_such_base"\n' + FLAT.format(name="child"))
    path = write(tmp_path / "s.toml", """
[suite]
name = "s"
[[runs]]
scenario = "no_such_scenario"
[[runs]]
scenario = "child.toml"
[[runs]]
scenario = "flat_standing"
name = "twice"
[[runs]]
scenario = "flat_standing"
name = "twice"
""")
    with pytest.raises(ConfigError) as caught:
        plan_runs(load_suite(str(path)).entries)
    text = str(caught.value)
    assert "run 1 (no_such_scenario): unknown scenario 'no_such_scenario'" in text
    assert "extends: 'no_such_base' is not a library file" in text
    assert "the name 'twice' is given to several runs" in text
