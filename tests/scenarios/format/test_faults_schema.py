"""``[[faults]]`` in scenario files: parsed with the fault plan's own checks, problems reported with the
rest of the file's, inherited whole through ``extends``, refused in direct mode for devices and the link."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator

from firmware_sim.fault_plan import FaultEvent
from scenarios.format.loader import ScenarioFileError, load_scenario, loads_scenario
from scenarios.format.schema import SEEDED, derive_seed
from scenarios.format.schema_json import scenario_json_schema

HEAD = '[scenario]\nname = "f"\nduration_s = 10\nmode = "{mode}"\n'
DROP = '[[faults]]\ntarget = "lrf"\nkind = "drop"\nrate = 0.05\nstart_s = 2\nduration_s = 5\n'
ROCK = '[[faults]]\ntarget = "world"\nkind = "rock_impact"\nspike_deg = 3.0\nstart_s = 4\n'


def problems(text: str) -> list[tuple[str, str]]:
    """The (key, message) problems of a refused scenario text."""
    with pytest.raises(ScenarioFileError) as info:
        loads_scenario(text)
    return info.value.problems


def test_faults_are_parsed_into_fault_events_in_file_order():
    scn = loads_scenario(HEAD.format(mode="hil") + DROP + ROCK)
    assert scn.faults == (FaultEvent(target="lrf", kind="drop", rate=0.05, start_s=2.0, duration_s=5.0),
                          FaultEvent(target="world", kind="rock_impact", spike_deg=3.0, start_s=4.0))
    assert [f.name for f in scn.faults_for("world")] == ["world.rock_impact"]
    assert [f.name for f in scn.faults_for(("lrf", "link"))] == ["lrf.drop"]
    assert loads_scenario(HEAD.format(mode="hil")).faults == ()


def test_bad_faults_are_reported_with_every_other_problem_of_the_file():
    text = (HEAD.format(mode="hil") + '[rover]\nspeed_m_s = 9\n' + DROP
            + '[[faults]]\ntarget = "lrf"\nkind = "dropp"\n'
            + '[[faults]]\ntarget = "amu"\nkind = "bias"\nduration_s = 2\nrate = 0.5\n'
            + '[[faults]]\ntarget = "lrf"\nkind = "silent"\nduration_s = -1\ncolour = "red"\n')
    found = dict(problems(text))
    assert "rover.speed_m_s" in found
    assert "'dropp' is not a fault of lrf" in found["faults[1].kind"]
    assert "amu.bias needs bias_deg" in found["faults[2].bias_deg"]
    assert "amu.bias takes no rate" in found["faults[2].rate"]
    assert "faults[3].duration_s" in found and "faults[3].colour" in found
    assert not any(key.startswith("faults[0]") for key in found)


def test_faults_must_be_an_array_of_tables():
    found = dict(problems('faults = "lrf.drop"\n' + HEAD.format(mode="hil")))
    assert "expected an array of tables [[faults]]" in found["faults"]


def test_device_and_link_faults_are_refused_in_direct_mode_world_faults_are_not():
    link = '[[faults]]\ntarget = "link"\nkind = "drop"\nrate = 0.1\n'
    found = dict(problems(HEAD.format(mode="direct") + DROP + ROCK + link))
    assert set(found) == {"faults[0].target", "faults[2].target"}
    assert 'only mode = "hil" runs' in found["faults[0].target"] and "lrf.drop" in found["faults[0].target"]
    assert loads_scenario(HEAD.format(mode="direct") + ROCK).faults[0].target == "world"


def test_the_command_line_mode_is_checked_against_the_faults_too(tmp_path: Path):
    path = tmp_path / "f.toml"
    path.write_text(HEAD.format(mode="hil") + DROP, encoding="utf-8")
    with pytest.raises(ScenarioFileError, match=r"faults\[0\]\.target"):
        load_scenario(path, mode="direct")


def test_extends_replaces_the_inherited_faults_whole(tmp_path: Path):
    (tmp_path / "base_f.toml").write_text("base = true\n" + HEAD.format(mode="hil") + DROP + ROCK,
                                          encoding="utf-8")
    child = tmp_path / "child.toml"
    child.write_text('extends = "base_f"\n[scenario]\nname = "c"\n', encoding="utf-8")
    assert [f.name for f in load_scenario(child).faults] == ["lrf.drop", "world.rock_impact"]
    child.write_text('extends = "base_f"\n[scenario]\nname = "c"\n[[faults]]\ntarget = "lrf"\n'
                     'kind = "reboot"\nstart_s = 3\n', encoding="utf-8")
    assert [f.name for f in load_scenario(child).faults] == ["lrf.reboot"]
    child.write_text('extends = "base_f"\nfaults = []\n[scenario]\nname = "c"\n', encoding="utf-8")
    assert load_scenario(child).faults == ()


def test_the_faults_seed_is_derived_and_leaves_the_other_seeds_as_they_were():
    scn = loads_scenario(HEAD.format(mode="hil") + DROP)
    assert "faults" in SEEDED and scn.seed_for("faults") == derive_seed(0, "faults")
    assert scn.seeds()["lrf"] == derive_seed(0, "lrf") and scn.seeds()["terrain"] == derive_seed(0, "terrain")


def test_the_json_schema_declares_faults_and_their_kinds_by_target():
    validator = Draft202012Validator(json.loads(json.dumps(scenario_json_schema())))

    good = tomllib.loads(HEAD.format(mode="hil") + DROP + ROCK)
    assert not list(validator.iter_errors(good))
    bad = tomllib.loads(HEAD.format(mode="hil") + '[[faults]]\ntarget = "world"\nkind = "drop"\n')
    assert list(validator.iter_errors(bad))
    extra = tomllib.loads(HEAD.format(mode="hil") + DROP + "colour = 1\n")
    assert list(validator.iter_errors(extra))
