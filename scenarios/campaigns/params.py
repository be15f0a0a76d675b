"""Campaign parameters: dotted keys into a scenario file, known from the scenario format's own declarations.

A parameter names one key of a scenario TOML file by its table and key, ``rover.speed_m_s`` or
``slip.profile``; ``scenario.duration_s`` for the [scenario] table, ``estimator.NAME`` for an
estimator option and ``terrain.params.NAME`` for a terrain generator's parameter. The list of known
parameters comes from ``scenarios.format.schema`` (every declared field of every table, [estimator]
included) and the parameters the terrain kinds declare; there is no second table of names here.
A campaign file may write a parameter as a quoted key (``"rover.speed_m_s" = ...``) or as TOML's own
dotted key (``rover.speed_m_s = ...``); each parameter is set in one place only.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Mapping
from typing import Any

from estimator.validation import field_specs
from scenarios.format.schema import SECTIONS

SCENARIO_PARAMETERS = ("scenario.duration_s", "scenario.description")
"""Keys of the [scenario] table a campaign may vary (the seed is the campaign's seeds axis)."""
RESERVED = {
    "scenario.seed": "the seed is set by [campaign] seeds",
    "scenario.mode": "campaigns run in direct mode",
    "scenario.name": "the name is the base scenario's",
}
"""Scenario keys a campaign may not set, with the reason."""
TERRAIN_PARAMS = "terrain.params."


def terrain_parameters() -> list[str]:
    """``terrain.params.NAME`` for every parameter any terrain kind declares (bench.terrain.kinds)."""
    from bench.terrain.heightfield import terrain_kinds, terrain_params

    names: set[str] = set()
    for kind in terrain_kinds():
        names |= set(field_specs(terrain_params(kind)))
    return [TERRAIN_PARAMS + n for n in sorted(names)]


def known_parameters(base: Mapping[str, Any]) -> list[str]:
    """Every parameter a campaign over the base scenario (its parsed TOML) may set."""
    out = list(SCENARIO_PARAMETERS)
    for table, cls in SECTIONS.items():
        out += [f"{table}.{name}" for name in field_specs(cls)]
    return out + terrain_parameters()


def unknown_parameter(name: str, known: list[str]) -> str | None:
    """Why ``name`` is not a parameter (None when it is one)."""
    if name in known:
        return None
    if name in RESERVED:
        return f"{name} cannot be varied: {RESERVED[name]}"
    return f"unknown parameter {name!r}; known parameters: {', '.join(known)}"


def set_parameter(data: dict[str, Any], name: str, value: Any) -> None:
    """Set a dotted parameter in a scenario's TOML data (tables created as needed)."""
    if name.startswith(TERRAIN_PARAMS):
        path = ["terrain", "params", name[len(TERRAIN_PARAMS):]]
    else:
        path = name.split(".", 1)
    node = data
    for part in path[:-1]:
        child = node.get(part)
        if not isinstance(child, dict):
            child = {}
            node[part] = child
        node = child
    node[path[-1]] = copy.deepcopy(value)


def run_data(base: Mapping[str, Any], settings: Mapping[str, Any], seed: int) -> dict[str, Any]:
    """The TOML data of one run: the base scenario with the settings and the seed, in direct mode."""
    data = copy.deepcopy(dict(base))
    for name, value in settings.items():
        set_parameter(data, name, value)
    table = data.setdefault("scenario", {})
    if isinstance(table, dict):
        table["seed"] = seed
        table["mode"] = "direct"
    return data


def run_key(data: Mapping[str, Any]) -> str:
    """A stable hash of everything that defines a run (its whole scenario data): 16 hex digits."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def label(value: Any) -> Any:
    """How a value shows in the results table: a scalar as it is, anything else as compact JSON."""
    if isinstance(value, bool | int | float | str):
        return value
    return json.dumps(value, separators=(",", ":"), default=str)


def _reaches(name: str, known: list[str]) -> bool:
    """Whether ``name`` is a parameter or the start of one (a table: ``rover``, ``terrain.params``)."""
    return name in known or any(p.startswith(name + ".") for p in known)


def dotted_entries(table: Mapping[str, Any], known: list[str], prefix: str = "") -> list[tuple[str, Any]]:
    """A table's entries with TOML's own dotted keys joined: ``rover.speed_m_s = 1`` parses as the table
    ``rover = {speed_m_s = 1}``; a table whose every key leads on to a parameter is read as those
    parameters (``terrain.params.n_rocks = 2`` sets that one terrain parameter, keeping the base's others).
    Repeats are kept (a quoted and a dotted key can meet)."""
    out: list[tuple[str, Any]] = []
    for key, value in table.items():
        name = prefix + key
        if isinstance(value, Mapping) and value and all(_reaches(f"{name}.{k}", known) for k in value):
            out += dotted_entries(value, known, name + ".")
        else:
            out.append((name, value))
    return out


def _overlap(a: str, b: str) -> bool:
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def clashes(owners: list[tuple[str, set[str]]]) -> list[tuple[str, str]]:
    """(entry, message) for every parameter that two campaign entries set (the same key, or a table and a
    key inside it): the later one would silently override the other and mislabel the runs."""
    out = []
    for j, (later, params_j) in enumerate(owners):
        for earlier, params_i in owners[:j]:
            for q in sorted(params_j):
                hit = next((p for p in sorted(params_i) if _overlap(p, q)), None)
                if hit is not None:
                    out.append((later, f"{q} is also set by {earlier} ({hit}); "
                                "set each parameter in one place"))
    return out


def parameter_settings(entries: list[tuple[str, Any]], known: list[str], where: str,
                       problems: list[tuple[str, str]]) -> dict[str, Any]:
    """Parameter settings (name -> value): unknown names and names given twice are problems."""
    out: dict[str, Any] = {}
    for name, item in entries:
        if (why := unknown_parameter(name, known)) is not None:
            problems.append((f"{where}.{name}", why))
        elif name in out:
            problems.append((f"{where}.{name}", "given twice (a quoted and a dotted key); set it once"))
        else:
            out[name] = item
    return out
