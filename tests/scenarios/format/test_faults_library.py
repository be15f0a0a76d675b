"""The fault catalogue (scenarios/library/faults/): one HIL scenario per fault kind, each fault_base plus its
own faults and criteria, each stating the exit it expects, that every line is accounted for and that no
alarm comes from bad data; every file valid against the published JSON schema."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator

from scenarios.format.loader import ScenarioFileError, load_scenario
from scenarios.format.schema_json import SCHEMA_FILE
from scenarios.registry import library_dir

ROOT = Path(__file__).resolve().parents[3]
FOLDER = Path(str(library_dir())) / "faults"
FILES = sorted(p for p in FOLDER.glob("*.toml") if p.stem != "fault_base")
EVERY_RUN = {"onboard_exit_code", "lines_accounted", "emitted_mismatch", "alarms_from_flagged_lines"}
"""What every scenario of the catalogue judges."""


def test_the_catalogue_has_one_scenario_per_kind_beside_its_base():
    assert (FOLDER / "fault_base.toml").is_file() and len(FILES) >= 8
    kinds = [f.name for path in FILES for f in load_scenario(path).faults]
    assert {k for k in kinds if kinds.count(k) > 1} <= {"lrf.silent"}  # 0.2 s and 2 s
    assert {"lrf.drop", "lrf.reboot", "amu.silent", "lrf.unstable", "lrf.bitflip", "lrf.silent",
            "can.unplug", "lrf.tcp_reset"} <= set(kinds)


def test_the_base_is_not_a_scenario_to_run():
    with pytest.raises(ScenarioFileError, match="base"):
        load_scenario(FOLDER / "fault_base.toml")


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_each_fault_scenario_extends_the_base_and_states_what_must_hold(path: Path):
    document = tomllib.loads(path.read_text(encoding="utf-8"))
    assert document["extends"] == "fault_base"
    scn = load_scenario(path)
    assert scn.name == path.stem and scn.mode == "hil" and scn.faults
    assert {c.metric for c in scn.criteria} >= EVERY_RUN
    assert scn.duration_s == 15.0 and scn.estimator.slip


@pytest.mark.parametrize("path", [*FILES, FOLDER / "fault_base.toml"], ids=lambda p: p.stem)
def test_each_file_is_valid_against_the_published_schema(path: Path):
    schema = json.loads((ROOT / SCHEMA_FILE).read_text(encoding="utf-8"))
    errors = list(Draft202012Validator(schema).iter_errors(tomllib.loads(path.read_text(encoding="utf-8"))))
    assert not errors, [e.message for e in errors]
