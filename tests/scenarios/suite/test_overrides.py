"""--set KEY=VALUE: a TOML value on a dotted key, refused as the file's own key would be."""

from __future__ import annotations

import pytest

from estimator.errors import ConfigError
from scenarios.suite.overrides import load, parse_set, parse_sets, parse_value


def test_values_are_toml_and_bare_words_strings():
    assert parse_value("0.03") == 0.03 and parse_value("true") is True and parse_value("hold") == "hold"
    assert parse_value("[[0, 0], [5, 1]]") == [[0, 0], [5, 1]] and parse_value('"5"') == "5"
    assert parse_set("rover.speed_m_s = 0.03") == ("rover.speed_m_s", 0.03)


@pytest.mark.parametrize("text", ["rover.speed_m_s", "=1", "rover..x=1"])
def test_malformed_set_is_refused(text):
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_set(text)


def test_a_key_twice_is_refused():
    with pytest.raises(ConfigError, match="given twice"):
        parse_sets(["tilt.plan=hold", "tilt.plan=nod"])


def test_overrides_reach_the_scenario():
    scenario = load("flat_standing", parse_sets(["tilt.plan=hold", "scenario.seed=5", "rover.speed_m_s=0.03",
                                                 "terrain.params.resolution_m=0.02"]))
    assert (scenario.tilt.plan, scenario.seed, scenario.rover.speed_m_s) == ("hold", 5, 0.03)
    assert scenario.terrain.params["resolution_m"] == 0.02


@pytest.mark.parametrize(("text", "said"), [
    ("rover.sped=1", "--set rover.sped=1: unknown key; valid keys: build, speed_m_s, stops"),
    ("rover.speed_m_s=0.9", "--set rover.speed_m_s=0.9: 0.9 is out of range; allowed 0 <= value <= 0.05"),
    ("tilt.plan=hld", "--set tilt.plan='hld': 'hld' is not a valid choice; allowed: 'sweep', 'hold', 'nod'"),
    ("rovr.speed_m_s=1", "--set rovr.speed_m_s=1: rovr: unknown table; valid tables: scenario,"),
    ("rover.speed_m_s.x=1", "--set rover.speed_m_s.x: rover.speed_m_s is 0.0, not a table"),
])
def test_bad_overrides_name_the_key_and_what_is_allowed(text, said):
    with pytest.raises(ConfigError) as caught:
        load("flat_standing", parse_sets([text]))
    assert said in str(caught.value)


def test_origin_per_key_names_the_suite_entry():
    with pytest.raises(ConfigError, match=r"runs\[2\]\.set rover\.speed_m_s=0\.9"):
        load("flat_standing", [("rover.speed_m_s", 0.9)], origin={"rover.speed_m_s": "runs[2].set"})
