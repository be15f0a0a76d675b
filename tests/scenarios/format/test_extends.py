"""``extends``: a scenario file laid over a library file; each slip history is slip_base plus its own keys."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from scenarios.format import loader
from scenarios.format.loader import ScenarioFileError, load_scenario, merge_tables, parse_scenario
from scenarios.registry import base_names, extending, find_scenario, list_scenarios, scenario_names
from scenarios.slip_research.histories import BASE_CRITERIA, HISTORIES, SLIP_CHECKS, STOPS

HISTORY_KEYS = {("scenario", "name"), ("scenario", "description"), ("scenario", "duration_s"),
                ("slip", "profile"), ("rover", "stops")}
"""What a slip history may say beyond ``extends``: its name, words, length, true slip and stands."""
FIGURE_16_KEYS = {("scenario", "mode"), ("criteria", "")}
"""slip_ramp (Figure 16) also runs in HIL mode and words its criteria its own way."""
ROOT = Path(__file__).resolve().parents[3]


def document(name: str) -> dict:
    """The raw TOML of a library file."""
    return tomllib.loads(find_scenario(name).read_text(encoding="utf-8"))


def own_keys(doc: dict) -> set[tuple[str, str]]:
    """(table, key) of everything a file sets, arrays of tables as (name, '')."""
    return {(t, k) for t, v in doc.items() if isinstance(v, dict) for k in v} | {
        (t, "") for t, v in doc.items() if isinstance(v, list)}


def test_the_histories_are_the_files_that_extend_slip_base():
    histories = extending("slip_base")
    assert len(histories) == 7 and all(name.startswith("slip_") for name in histories)
    assert base_names() == ["slip_base"] and "slip_base" not in scenario_names()
    assert "slip_base" not in list_scenarios() and set(histories) <= set(list_scenarios())
    assert sorted(HISTORIES) == histories


@pytest.mark.parametrize("name", extending("slip_base"))
def test_a_history_says_only_its_name_length_and_true_slip(name):
    doc = document(name)
    allowed = HISTORY_KEYS | (FIGURE_16_KEYS if name == "slip_ramp" else set())
    assert doc["extends"] == "slip_base" and own_keys(doc) <= allowed
    assert own_keys(doc) >= {("scenario", "name"), ("scenario", "duration_s"), ("slip", "profile")}


@pytest.mark.parametrize("name", extending("slip_base"))
def test_a_history_resolves_to_slip_base_plus_its_own_keys(name):
    """Built by hand from the two raw files (no merge function): the base's tables, the history's keys set."""
    doc, expected = document(name), copy.deepcopy(document("slip_base"))
    del expected["base"]
    for table, key in own_keys(doc):
        if key:
            expected.setdefault(table, {})[key] = doc[table][key]
        else:
            expected[table] = doc[table]
    scenario = load_scenario(name)
    assert scenario == parse_scenario(expected, "expected")
    assert HISTORIES[name] == scenario.slip.profile and STOPS.get(name, ()) == scenario.rover.stops


def test_the_histories_criteria_are_slip_bases():
    base = document("slip_base")["criteria"]
    assert [(c.metric, c.op, c.text) for c in BASE_CRITERIA] == [
        (c["metric"], c["op"], c["text"]) for c in base]
    assert set(SLIP_CHECKS) < {c.metric for c in BASE_CRITERIA}
    for name in extending("slip_base"):
        assert {c.metric for c in load_scenario(name).criteria} == {c.metric for c in BASE_CRITERIA}, name


def test_the_slip_history_campaign_runs_exactly_the_histories():
    campaign = tomllib.loads((ROOT / "scenarios/campaigns/library/slip_histories.toml").read_text("utf-8"))
    assert sorted(campaign["campaign"]["scenario"]) == extending("slip_base")


def test_tables_merge_at_every_depth_and_other_values_replace():
    base = {"scenario": {"name": "a", "seed": 3}, "terrain": {"kind": "x", "params": {"p": 1, "q": 2}},
            "slip": {"profile": [[0, 0], [1, 1]]}, "criteria": [{"metric": "m"}]}
    over = {"scenario": {"name": "b"}, "terrain": {"params": {"q": 5}}, "slip": {"profile": [[0, 0.5]]},
            "criteria": []}
    assert merge_tables(base, over) == {
        "scenario": {"name": "b", "seed": 3}, "terrain": {"kind": "x", "params": {"p": 1, "q": 5}},
        "slip": {"profile": [[0, 0.5]]}, "criteria": []}
    assert base["terrain"]["params"] == {"p": 1, "q": 2}, "the inherited document is not changed"


@pytest.fixture
def library(tmp_path, monkeypatch):
    """A private library: write(name, text) adds a file that ``extends`` may name."""
    files: dict[str, Path] = {}
    monkeypatch.setattr(loader, "library_files", lambda: dict(files))

    def write(name: str, text: str) -> Path:
        files[name] = tmp_path / f"{name}.toml"
        files[name].write_text(text, encoding="utf-8")
        return files[name]
    return write


def test_a_file_extends_a_library_file_and_overrides_its_keys(library):
    library("common", 'base = true\n[scenario]\nseed = 4\nmode = "direct"\n[rover]\nspeed_m_s = 0.01\n')
    path = library("mine", 'extends = "common"\n[scenario]\nname = "mine"\nduration_s = 5\n'
                           "[rover]\nspeed_m_s = 0.03\n")
    scn = load_scenario(path)
    assert (scn.name, scn.seed, scn.mode, scn.rover.speed_m_s) == ("mine", 4, "direct", 0.03)


def test_an_unknown_name_is_refused_naming_the_file_and_the_allowed_names(library):
    library("common", "base = true\n")
    path = library("mine", 'extends = "comon"\n[scenario]\nname = "mine"\nduration_s = 5\n')
    with pytest.raises(ScenarioFileError) as info:
        load_scenario(path)
    assert str(path) in str(info.value)
    assert "extends: 'comon' is not a library file; allowed: common, mine" in str(info.value)


def test_a_cycle_is_refused_naming_it(library):
    library("a", 'extends = "b"\n')
    library("b", 'extends = "c"\n')
    path = library("c", 'extends = "a"\n[scenario]\nname = "c"\nduration_s = 5\n')
    with pytest.raises(ScenarioFileError, match=r"extends: 'c' closes a cycle \(c -> a -> b -> c\)"):
        load_scenario(path)
    self_loop = library("d", 'extends = "d"\n')
    with pytest.raises(ScenarioFileError, match=r"'d' closes a cycle \(d -> d\)"):
        load_scenario(self_loop)


def test_a_base_is_not_run_and_base_must_be_a_boolean(library):
    with pytest.raises(ScenarioFileError, match="base: true: this file is a base of other scenarios"):
        load_scenario("slip_base")
    path = library("odd", 'base = "yes"\n[scenario]\nname = "odd"\nduration_s = 5\n')
    with pytest.raises(ScenarioFileError, match=r"base: expected a boolean \(true marks a base file\), got"):
        load_scenario(path)
