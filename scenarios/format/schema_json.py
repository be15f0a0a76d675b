"""The scenario format as a JSON Schema, generated from the same declarations the loader checks.

``python -m scenarios.format.schema_json docs/scenario.schema.json`` writes it (a test keeps the file in
step). Editors that read JSON Schemas for TOML complete and check scenario files with it. The loader
checks a little more than the schema can say: cross-field rules (``relations``), a strictly increasing
slip profile, and metrics that only some runs produce.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from bench.terrain.heightfield import terrain_kinds, terrain_params
from estimator.protocols.telemetry.definitions import Field
from estimator.validation import table_schema
from firmware_sim.fault_plan import FAULT_KINDS, FaultEvent
from scenarios.format.commands import COMMANDS, ScheduledCommand, field_range
from scenarios.format.criteria import Criterion
from scenarios.format.schema import SCENARIO_KEYS, SECTIONS, Scenario, TerrainConfig

SCHEMA_FILE = "docs/scenario.schema.json"
"""Where the project keeps the published schema (relative to the repository root)."""


def _terrain_schema() -> dict[str, Any]:
    """[terrain], with [terrain.params] declared per kind (the default kind when ``kind`` is absent)."""
    out = table_schema(TerrainConfig)
    cases = [{"if": {"properties": {"kind": {"const": kind}}, "required": ["kind"]},
              "then": {"properties": {"params": table_schema(terrain_params(kind))}}}
             for kind in terrain_kinds()]
    cases.append({"if": {"not": {"required": ["kind"]}},
                  "then": {"properties": {"params": table_schema(terrain_params(TerrainConfig.kind))}}})
    out["allOf"] = cases
    return out


def _faults_schema() -> dict[str, Any]:
    """[[faults]]: each fault's fields, its kind one of its target's (firmware_sim.fault_plan.FAULT_KINDS)."""
    item = table_schema(FaultEvent)
    item["allOf"] = [{"if": {"properties": {"target": {"const": target}}, "required": ["target"]},
                      "then": {"properties": {"kind": {"enum": list(kinds)}}}}
                     for target, kinds in FAULT_KINDS.items()]
    return {"type": "array", "description": "scheduled faults: a device, the world or the link breaks at "
                                            "start_s (from the onboard's first command)", "items": item}


def _fields_schema(fields: tuple[Field, ...]) -> dict[str, Any]:
    """A command's ``fields`` table: exactly its fields, each an integer in its range."""
    properties = {f.name: {"type": "integer", "minimum": field_range(f)[0], "maximum": field_range(f)[1],
                           "description": f.doc} for f in fields}
    return {"type": "object", "properties": properties, "required": [f.name for f in fields],
            "additionalProperties": False}


def _commands_schema() -> dict[str, Any]:
    """[[commands]]: each command's time and name, its fields those of its name (the interface document's)."""
    item = table_schema(ScheduledCommand)
    item["allOf"] = [{"if": {"properties": {"command": {"const": name}}, "required": ["command"]},
                      "then": {"properties": {"fields": _fields_schema(fields)},
                               "required": ["fields"] if fields else []}}
                     for name, fields in COMMANDS.items()]
    return {"type": "array", "description": "ground commands a HIL run sends, signed, at at_s (from the "
                                            "onboard's first command); refused in direct mode", "items": item}


def scenario_json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a scenario file.

    A file that ``extends`` another, or is a ``base``, may leave out what is otherwise required (the
    [scenario] table's name and duration): it comes from the file extended, or from the one extending.
    """
    scenario = table_schema(Scenario, SCENARIO_KEYS, "the scenario's name, duration, seed and mode")
    required = scenario.pop("required", [])
    properties: dict[str, Any] = {
        "extends": {"type": "string", "description": "a library file this one extends: its tables merged "
                                                     "key by key, other values (arrays too) replaced"},
        "base": {"type": "boolean", "description": "true: a base other files extend, not a scenario to run"},
        "scenario": scenario}
    for name, cls in SECTIONS.items():
        properties[name] = _terrain_schema() if name == "terrain" else table_schema(cls)
    properties["faults"] = _faults_schema()
    properties["commands"] = _commands_schema()
    properties["criteria"] = {"type": "array", "description": "predicates on the run's metrics",
                              "items": table_schema(Criterion)}
    complete = {"required": ["scenario"], "properties": {"scenario": {"required": required}}}
    base = {"required": ["base"], "properties": {"base": {"const": True}}}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "rover-bench scenario file (TOML)",
            "description": (__doc__ or "").strip().splitlines()[0],
            "type": "object", "properties": properties,
            "anyOf": [{"required": ["extends"]}, base, complete],
            "additionalProperties": False}


def dumps() -> str:
    """The schema as the text of the published file."""
    return json.dumps(scenario_json_schema(), indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the schema to the given path (default: docs/scenario.schema.json)."""
    args = sys.argv[1:] if argv is None else argv
    target = Path(args[0] if args else SCHEMA_FILE)
    target.write_text(dumps(), encoding="utf-8")
    print(f"written: {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
