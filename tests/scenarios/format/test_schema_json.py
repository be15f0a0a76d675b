"""The published JSON Schema of the scenario format: generated from the declarations, true for the library."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator

from scenarios.format.loader import read_scenario
from scenarios.format.schema_json import SCHEMA_FILE, dumps
from scenarios.registry import base_names, find_scenario, scenario_names
from tests.scenarios.format.test_check_cli import BAD, HEAD

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def validator() -> Draft202012Validator:
    """A validator of the published schema file (itself checked against the meta-schema)."""
    schema = json.loads((ROOT / SCHEMA_FILE).read_text(encoding="utf-8"))
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


def test_the_published_schema_is_the_one_the_declarations_generate():
    assert (ROOT / SCHEMA_FILE).read_text(encoding="utf-8") == dumps(), (
        f"{SCHEMA_FILE} is out of date: python -m scenarios.format.schema_json {SCHEMA_FILE}")


@pytest.mark.parametrize("name", [*scenario_names(), *base_names()])
def test_every_library_file_validates(validator, name):
    data = tomllib.loads(find_scenario(name).read_text(encoding="utf-8"))
    assert [e.message for e in validator.iter_errors(data)] == []


@pytest.mark.parametrize("name", scenario_names())
def test_every_library_scenario_validates_whole_once_its_extends_is_resolved(validator, name):
    data, _ = read_scenario(name)
    assert "extends" not in data and "base" not in data
    assert [e.message for e in validator.iter_errors(data)] == []


def test_only_a_file_that_extends_or_is_a_base_may_leave_out_the_required_keys(validator):
    assert not validator.is_valid({"scenario": {"name": "x"}})
    assert validator.is_valid({"extends": "slip_base", "scenario": {"name": "x"}})
    assert validator.is_valid({"base": True, "terrain": {"kind": "flat"}})
    assert not validator.is_valid({"base": False, "terrain": {"kind": "flat"}})
    assert not validator.is_valid({"extends": 3, "scenario": {"name": "x", "duration_s": 1}})


@pytest.mark.parametrize("name", list(BAD))
def test_the_schema_refuses_the_bad_files_too(validator, name):
    data = tomllib.loads(HEAD + BAD[name][0])
    errors = list(validator.iter_errors(data))
    assert errors, name


def test_terrain_params_follow_the_kind():
    schema = json.loads(dumps())
    case = Draft202012Validator(schema)
    base = tomllib.loads(HEAD)
    ok = dict(base, terrain={"kind": "undulating", "params": {"n_rocks": 3}})
    wrong_kind = dict(base, terrain={"kind": "sandbox", "params": {"n_rocks": 3}})
    default_kind = dict(base, terrain={"params": {"n_rocks": 3}})
    assert case.is_valid(ok) and not case.is_valid(wrong_kind) and not case.is_valid(default_kind)
