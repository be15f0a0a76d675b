"""The resolved scenario written back out as TOML loads back as the same scenario."""

from __future__ import annotations

import tomllib

import pytest

from scenarios.format.loader import load_scenario, loads_scenario
from scenarios.registry import scenario_names
from scenarios.suite import toml_text
from scenarios.suite.provenance import scenario_record


@pytest.mark.parametrize("name", scenario_names())
def test_every_library_scenario_round_trips(name):
    scenario = load_scenario(name)
    assert loads_scenario(toml_text.scenario_toml(scenario)) == scenario


def test_values_and_keys_are_toml():
    document = {"a": 1, "b": [[0.0, 1.5], [2.0, 3.0]], "c": {"x y": "q\"uote", "n": float("inf")},
                "rows": [{"k": True}, {"k": False}]}
    assert tomllib.loads(toml_text.dumps(document)) == document


def test_record_hashes_the_text_it_keeps():
    import hashlib

    record = scenario_record(load_scenario("flat_standing"), [("rover.speed_m_s", 0.01)])
    assert record["sha256"] == hashlib.sha256(record["toml"].encode()).hexdigest()
    assert record["overrides"] == {"rover.speed_m_s": 0.01}
