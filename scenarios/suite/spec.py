"""The suite file (TOML), read strictly: every problem named with its key, and nothing runs.

::

    [suite]
    name = "ci"                                # required
    description = "..."
    include = ["../library/faults/*.toml"]     # optional: globs (relative to this file), one run each

    [[runs]]
    scenario = "ramp_pitch"                    # required: a library name or a path relative to this file
    name = "ramp_pitch_fast"                   # optional: the run's folder (default: the scenario's name)
    seeds = [1, 2, 3]                          # optional: one run per seed (default: the scenario's seed)
    mode = "direct"                            # optional: "hil" or "direct" (default: the scenario's)
    set = { "rover.speed_m_s" = 0.03 }         # optional: --set overrides of this run

    [[known_failures]]
    run = "can_unplug"                         # a run of this suite (its name)
    reason = "false alarms after the reconnect"  # required: why it fails, what would fix it

A known failure is strict, as pytest's ``xfail(strict=True)``: the run failing its criteria is reported
``xfail`` (with its reason) and does not fail the suite; the run passing is ``xpass`` and fails it (the
entry must go); a run that could not run stays an error.

A name without a path (``faults``) is the installed suite ``scenarios/suites/NAME.toml``.
"""

from __future__ import annotations

import glob
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from estimator.validation import (
    REQUIRED,
    BadValueError,
    Problem,
    Validated,
    check_integer,
    check_table,
    check_tables,
    custom,
    field_specs,
    format_problems,
    loads_toml,
    show,
    text,
)
from scenarios.format.schema import MAX_SEED, MODES
from scenarios.registry import is_path

SUITE_TABLES = ("suite", "runs", "known_failures")
"""Top-level tables of a suite file."""


def _seeds(value: Any) -> tuple[int, ...] | None:
    """A non-empty array of distinct integer seeds (None: the scenario's own)."""
    if value is None:
        return None
    if not isinstance(value, list | tuple) or not value:
        raise BadValueError(f"{show(value)} is not allowed; allowed: a non-empty array of integers >= 0")
    seeds = tuple(check_integer(v, 0, MAX_SEED) for v in value)
    if len(set(seeds)) != len(seeds):
        raise BadValueError(f"{show(value)}: seeds repeat; allowed: distinct integers >= 0")
    return seeds


def flatten(table: Mapping[str, Any], prefix: str = "") -> tuple[tuple[str, Any], ...]:
    """A table of overrides as (dotted key, value): ``{rover = {speed_m_s = 1}}`` and
    ``{"rover.speed_m_s" = 1}`` both give ``rover.speed_m_s``."""
    out: list[tuple[str, Any]] = []
    for key, value in table.items():
        if isinstance(value, Mapping) and value:
            out += flatten(value, f"{prefix}{key}.")
        else:
            out.append((prefix + key, value))
    return tuple(out)


def _settings(value: Any) -> tuple[tuple[str, Any], ...]:
    """A table of dotted scenario keys and their values (kept as (key, value) pairs)."""
    if isinstance(value, tuple) and all(isinstance(p, tuple) and len(p) == 2 for p in value):
        return value  # already read
    if not isinstance(value, Mapping):
        raise BadValueError(f"expected a table of dotted keys, e.g. {{ \"rover.speed_m_s\" = 0.03 }}, "
                            f"got {show(value)}")
    pairs = flatten(value)
    names = [k for k, _ in pairs]
    twice = sorted({k for k in names if names.count(k) > 1})
    if twice:
        raise BadValueError(f"{', '.join(twice)} given twice (a quoted and a dotted key); set each once")
    return pairs


def _name(value: Any) -> str:
    """A run name that is also a folder name: letters, digits, '_', '-', '.'."""
    if not isinstance(value, str) or (value and (value.strip(".") == "" or not all(
            c.isalnum() or c in "_-." for c in value))):
        raise BadValueError(f"{show(value)} is not allowed; allowed: letters, digits, '_', '-' and '.' "
                            "(the run's folder)")
    return value


def _mode(value: Any) -> str | None:
    """A scenario mode (None: the scenario's own)."""
    if value is None:
        return None
    if value not in MODES:
        allowed = ", ".join(repr(m) for m in MODES)
        raise BadValueError(f"{show(value)} is not a valid choice; allowed: {allowed}")
    return str(value)


def _globs(value: Any) -> tuple[str, ...]:
    """An array of non-empty glob patterns."""
    if not isinstance(value, list | tuple) or not all(isinstance(v, str) and v.strip() for v in value):
        raise BadValueError(f"{show(value)} is not allowed; allowed: an array of glob patterns (strings)")
    return tuple(value)


@dataclass(frozen=True)
class SuiteTable(Validated):
    """The [suite] table: its name, description, and globs of scenario files to include."""

    name: str = text(REQUIRED, nonempty=True, doc="the suite's name")
    description: str = text("")
    include: tuple[str, ...] = custom((), _globs, schema={"type": "array", "items": {"type": "string"}},
                                      doc="globs of scenario files (relative to this file), one run each")


@dataclass(frozen=True)
class RunEntry(Validated):
    """One [[runs]] entry: a scenario, optionally its name, seeds, mode and overrides."""

    scenario: str = text(REQUIRED, nonempty=True, doc="a library name or a path relative to the suite file")
    name: str = custom("", _name, schema={"type": "string"}, doc="the run's name and folder")
    seeds: tuple[int, ...] | None = custom(None, _seeds, schema={"type": "array",
                                                                 "items": {"type": "integer"}},
                                           doc="one run per seed (default: the scenario's own seed)")
    mode: str | None = custom(None, _mode, schema={"enum": list(MODES)},
                       doc="hil or direct (default: the scenario's own)")
    set: tuple[tuple[str, Any], ...] = custom((), _settings, schema={"type": "object"},
                                              doc="overrides: dotted scenario keys and their values")


@dataclass(frozen=True)
class KnownFailure(Validated):
    """One [[known_failures]] entry: a run of the suite expected to fail its criteria, and why."""

    run: str = custom(REQUIRED, _name, schema={"type": "string"}, doc="the run's name")
    reason: str = text(REQUIRED, nonempty=True, doc="why it fails (shown with the verdict)")


@dataclass(frozen=True)
class Suite:
    """A parsed suite: its name, description, source file, run entries (includes expanded) and the
    reasons of its known failures by run name."""

    name: str
    description: str
    source: str
    entries: tuple[RunEntry, ...]
    known_failures: Mapping[str, str] = field(default_factory=dict)


class SuiteFileError(ConfigError):
    """A suite file was refused; ``problems`` lists every (key path, message) found."""

    def __init__(self, source: str, problems: list[Problem]) -> None:
        super().__init__(format_problems(source, problems))
        self.problems = problems


def suites_dir() -> Path:
    """The folder of the installed suite files (package data ``scenarios/suites``)."""
    return Path(str(resources.files("scenarios") / "suites"))


def suite_names() -> list[str]:
    """Names of the installed suites."""
    folder = suites_dir()
    return sorted(p.stem for p in folder.glob("*.toml")) if folder.is_dir() else []


def find_suite(name_or_path: str) -> Path:
    """The file of an installed suite name or a path; ConfigError listing the installed ones."""
    if is_path(name_or_path):
        path = Path(name_or_path)
        if not path.is_file():
            raise ConfigError(f"--suite {path}: suite file not found")
        return path
    path = suites_dir() / f"{name_or_path}.toml"
    if not path.is_file():
        raise ConfigError(f"--suite {name_or_path!r}: unknown suite; installed suites: "
                          f"{', '.join(suite_names()) or 'none'} (or give a path to a .toml file)")
    return path


def load_suite(name_or_path: str) -> Suite:
    """Read and check a suite file; SuiteFileError (a ConfigError) names every problem."""
    path = find_suite(name_or_path)
    source = str(path)
    try:
        data = loads_toml(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: TOML syntax error: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{source}: cannot read suite file: {exc}") from None
    suite, problems = parse_suite(data, source, path.parent)
    if problems or suite is None:
        raise SuiteFileError(source, problems)
    return suite


def parse_suite(data: Mapping[str, Any], source: str, folder: Path) -> tuple[Suite | None, list[Problem]]:
    """A suite from its TOML data (paths relative to ``folder``), and every problem found."""
    problems: list[Problem] = [(k, f"unknown table; valid tables: {', '.join(SUITE_TABLES)}")
                               for k in data if k not in SUITE_TABLES]
    if "suite" not in data:
        keys = ", ".join(field_specs(SuiteTable))
        problems.append(("suite", f"missing required table [suite] (keys: {keys})"))
    head, found = check_table(SuiteTable, data.get("suite", {}), "suite")
    problems += found
    runs = data.get("runs", [])
    if not isinstance(runs, list):
        problems.append(("runs", f"expected an array of tables [[runs]], got {show(runs)}"))
        runs = []
    entries: list[RunEntry] = []
    for i, item in enumerate(runs):
        values, found = check_table(RunEntry, item, f"runs[{i}]")
        problems += found
        if not found:
            entries.append(_relative(RunEntry(**values), folder))
    for i, pattern in enumerate(head.get("include", ())):
        matched = _included(pattern, folder)
        if not matched:
            problems.append((f"suite.include[{i}]", f"{pattern!r} matches no scenario file (looked in "
                                                    f"{(folder / pattern).parent}); a suite needs runs"))
        entries += [RunEntry(scenario=str(p)) for p in matched]
    if not problems and not entries:
        problems.append(("runs", "the suite has no run: add [[runs]] entries or suite.include globs"))
    known, found = _known_failures(data.get("known_failures", []))
    problems += found
    if problems:
        return None, problems
    return Suite(head["name"], head.get("description", ""), source, tuple(entries), known), []


def _known_failures(items: Any) -> tuple[dict[str, str], list[Problem]]:
    """The [[known_failures]] entries as {run name: reason}, and every problem (a name given twice)."""
    entries, problems = check_tables(KnownFailure, items, "known_failures")
    names = [item.get("run") if isinstance(item, Mapping) else None
             for item in (items if isinstance(items, list) else [])]
    problems += [(f"known_failures[{i}].run", f"{name!r} is listed twice")
                 for i, name in enumerate(names) if name is not None and name in names[:i]]
    return {entry.run: entry.reason for entry in entries}, problems


def _relative(entry: RunEntry, folder: Path) -> RunEntry:
    """The entry with a scenario path made absolute against the suite's folder (names stay names)."""
    if not is_path(entry.scenario) or Path(entry.scenario).is_absolute():
        return entry
    try:
        path = (folder / entry.scenario).resolve()
    except (OSError, ValueError):  # no path the system takes (a NUL byte): loading it says not found
        return entry
    return RunEntry(scenario=str(path), name=entry.name, seeds=entry.seeds, mode=entry.mode, set=entry.set)


def _included(pattern: str, folder: Path) -> list[Path]:
    """The scenario files a glob matches, sorted; base files (``base = true``) left out."""
    full = pattern if Path(pattern).is_absolute() else str(folder / pattern)
    out = []
    for name in sorted(glob.glob(full, recursive=True)):
        path = Path(name).resolve()
        if path.is_file() and path.suffix == ".toml" and not _is_base(path):
            out.append(path)
    return out


def _is_base(path: Path) -> bool:
    try:
        return loads_toml(path.read_text(encoding="utf-8")).get("base") is True
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
        return False
