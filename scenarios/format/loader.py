"""Read a scenario TOML file strictly: every problem of the file reported in one ConfigError, nothing runs.

A file may start with ``extends = "NAME"``: it is then the library file NAME (itself resolved the same
way) with this file's keys laid over it. Tables merge key by key, at every depth; any other value, an
array included (a ``profile``, the ``[[faults]]``, ``[[commands]]``, ``[[criteria]]``), replaces the
inherited one whole. NAME is a file of the library or, failing that, a file beside the extending one
(the fault catalogue's ``scenarios/library/faults/*.toml`` extend their ``fault_base``). A library file with
``base = true`` is such a common part: not a scenario to run, and not listed as one.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from estimator.validation import (
    BadValueError,
    Problem,
    check_integer,
    check_table,
    check_tables,
    format_problems,
    loads_toml,
    show,
)
from firmware_sim.fault_plan import parse_faults
from scenarios.format.commands import command_problems, parse_commands
from scenarios.format.criteria import Criterion
from scenarios.format.schema import (
    MAX_SEED,
    MODES,
    SCENARIO_KEYS,
    SECTIONS,
    TABLES,
    Scenario,
    criteria_problems,
    fault_problems,
)
from scenarios.registry import find_scenario, library_files

TOP_KEYS = ("extends", "base")
"""Top-level keys beside the tables: the library file this one extends, and the mark of a base file."""


class ScenarioFileError(ConfigError):
    """A scenario file was refused; ``problems`` lists every (key path, message) found."""

    def __init__(self, source: str, problems: list[Problem]) -> None:
        super().__init__(format_problems(source, problems))
        self.source = source
        self.problems = problems


def load_scenario(name_or_path: str | Path, seed: int | None = None, *, mode: str | None = None) -> Scenario:
    """Load a library scenario by name or a .toml file; ``seed``/``mode`` override the file's values."""
    data, source = read_scenario(name_or_path)
    return parse_scenario(data, source, seed=seed, mode=mode)


def read_scenario(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The TOML document of a scenario (library name or file), its ``extends`` resolved; and its source."""
    file = find_scenario(name_or_path)
    source = str(file)
    return resolve_extends(_document(file, source), source), source


def _document(file: Any, source: str) -> dict[str, Any]:
    try:
        return loads_toml(file.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: TOML syntax error: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{source}: cannot read scenario file: {exc}") from None


def resolve_extends(data: Mapping[str, Any], source: str, chain: tuple[str, ...] = ()) -> dict[str, Any]:
    """``data`` laid over the library file it ``extends`` (resolved first), without the key itself.

    ScenarioFileError naming ``source`` for an unknown name (listing the allowed ones) or a cycle.
    """
    if "extends" not in data:
        return dict(data)
    name, files = data["extends"], {**_beside(source), **library_files()}
    if not isinstance(name, str) or name not in files:
        raise ScenarioFileError(source, [("extends", f"{show(name)} is not a library file; allowed: "
                                                     + ", ".join(files))])
    seen = (*chain, Path(source).stem)
    if name in seen:
        cycle = " -> ".join((*seen, name))
        raise ScenarioFileError(source, [("extends", f"{show(name)} closes a cycle ({cycle}); a file may not "
                                                     "extend itself, even through others")])
    parent_source = str(files[name])
    parent = resolve_extends(_document(files[name], parent_source), parent_source, seen)
    parent.pop("base", None)
    return merge_tables(parent, {k: v for k, v in data.items() if k != "extends"})


def _beside(source: str) -> dict[str, Any]:
    """The .toml files in the folder of ``source`` by name (what it may extend beside the library)."""
    folder = Path(source).parent
    try:
        return {f.stem: f for f in sorted(folder.glob("*.toml")) if f.is_file()} if folder.is_dir() else {}
    except OSError:
        return {}


def merge_tables(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` laid on ``base``: a table merges key by key (at every depth), any other value replaces."""
    out = dict(base)
    for key, value in over.items():
        inherited = out.get(key)
        if isinstance(inherited, Mapping) and isinstance(value, Mapping):
            out[key] = merge_tables(inherited, value)
        else:
            out[key] = value
    return out


def loads_scenario(toml_text: str, source: str = "<string>", **overrides: Any) -> Scenario:
    """Parse scenario TOML text (tests, tools); same checks as ``load_scenario``."""
    try:
        data = loads_toml(toml_text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: TOML syntax error: {exc}") from None
    return parse_scenario(data, source, **overrides)


def parse_scenario(data: Mapping[str, Any], source: str, *, seed: int | None = None,
                   mode: str | None = None, measure: str = "scenario") -> Scenario:
    """Check a parsed TOML document against the schema and build the Scenario (or raise with all problems).

    ``measure``: what the caller measures (a campaign's ``line_travel`` produces other metrics).
    """
    if "extends" in data:
        data = resolve_extends(data, source)
    problems = [(key, f"unknown table; valid tables: {', '.join(TABLES)} (and the keys "
                      f"{', '.join(TOP_KEYS)})") for key in data if key not in (*TABLES, *TOP_KEYS)]
    problems += _base_problems(data.get("base"))
    kwargs, found = _scenario_table(data, seed, mode)
    problems += found
    for name, cls in SECTIONS.items():
        values, found = check_table(cls, data.get(name, {}), name)
        problems += found
        kwargs[name] = values
    faults, found = parse_faults(data.get("faults", []))
    problems += found
    problems += fault_problems(tuple(faults), kwargs.get("mode", Scenario.mode))
    commands, found = parse_commands(data.get("commands", []))
    problems += found + command_problems(tuple(commands), kwargs.get("mode", Scenario.mode))
    criteria, found = _criteria(data.get("criteria", []))
    problems += found
    if not any(key.startswith("estimator") for key, _ in problems):
        estimator = SECTIONS["estimator"](**kwargs["estimator"])
        problems += criteria_problems(tuple(criteria), estimator, kwargs.get("mode", Scenario.mode), measure)
    if problems:
        raise ScenarioFileError(source, problems)
    sections = {name: SECTIONS[name](**kwargs.pop(name)) for name in SECTIONS}
    return Scenario(**kwargs, **sections, faults=tuple(faults), commands=tuple(commands),
                    criteria=tuple(criteria), source=source)


def _base_problems(base: Any) -> list[Problem]:
    if base is None or base is False:
        return []
    if base is True:
        return [("base", "true: this file is a base of other scenarios, not one to run; a scenario file "
                         "extends it (extends = \"NAME\") and adds its own keys")]
    return [("base", f"expected a boolean (true marks a base file), got {show(base)}")]


def _scenario_table(data: Mapping[str, Any], seed: int | None,
                    mode: str | None) -> tuple[dict[str, Any], list[Problem]]:
    if "scenario" not in data:
        return {}, [("scenario", "missing required table [scenario] (keys: " + ", ".join(SCENARIO_KEYS)
                     + ")")]
    values, problems = check_table(Scenario, data["scenario"], "scenario", SCENARIO_KEYS)
    if seed is not None:
        try:
            values["seed"] = check_integer(seed, 0, MAX_SEED)
        except BadValueError as exc:
            problems.append(("--seed", str(exc)))
    if mode is not None:
        if mode not in MODES:
            problems.append(("--mode", f"{show(mode)} is not a valid choice; allowed: "
                                       + ", ".join(repr(m) for m in MODES)))
        values["mode"] = mode
    return values, problems


def _criteria(items: Any) -> tuple[list[Criterion], list[Problem]]:
    return check_tables(Criterion, items, "criteria")
