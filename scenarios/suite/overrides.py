"""``--set KEY=VALUE``: a dotted key of a scenario file (``rover.speed_m_s``, ``tilt.plan``,
``scenario.seed``, ``terrain.params.n_rocks``) set to a TOML value, checked by the scenario loader itself.

The value is read as TOML (``0.03``, ``true``, ``[[0, 0], [5, 1]]``, ``"hold"``); text that is not a TOML
value is taken as a string (``tilt.plan=hold``). Every problem names the ``--set`` key that caused it with
the keys or values allowed, as a problem of the file would.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from estimator.validation import Problem, loads_toml, show
from scenarios.format.loader import ScenarioFileError, parse_scenario, read_scenario
from scenarios.format.schema import Scenario

Override = tuple[str, Any]
"""A dotted key and its value."""


def parse_value(text: str) -> Any:
    """A TOML value; text that is none (a bare word) is the string itself."""
    try:
        return loads_toml(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(text: str) -> Override:
    """``KEY=VALUE`` of ``--set`` as (key, value); ConfigError when it has no ``=`` or no key."""
    name, sep, raw = text.partition("=")
    name = name.strip()
    parts = name.split(".")
    if not sep or not name or not all(parts):
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE with a dotted key, e.g. rover.speed_m_s=0.03")
    return name, parse_value(raw.strip())


def parse_sets(texts: Sequence[str]) -> list[Override]:
    """Every ``--set`` argument parsed; a key given twice is refused (the later would hide the former)."""
    out = [parse_set(t) for t in texts]
    seen: set[str] = set()
    for name, _ in out:
        if name in seen:
            raise ConfigError(f"--set {name}: given twice; set each key once")
        seen.add(name)
    return out


Origin = str | Mapping[str, str]
"""Where overrides came from, named in problems: one name (``--set``) or one per key (``runs[0].set``)."""


def _origin(origin: Origin, name: str) -> str:
    return origin if isinstance(origin, str) else origin.get(name, "--set")


def apply(data: Mapping[str, Any], overrides: Sequence[Override],
          origin: Origin = "--set") -> tuple[dict[str, Any], list[Problem]]:
    """A copy of the scenario data with each dotted key set (tables made as needed), and the problems of
    keys that lead through a value that is not a table."""
    out = copy.deepcopy(dict(data))
    problems: list[Problem] = []
    for name, item in overrides:
        *parents, last = name.split(".")
        node = out
        for i, part in enumerate(parents):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                where = ".".join(parents[: i + 1])
                problems.append((f"{_origin(origin, name)} {name}", f"{where} is {show(child)}, not a table"))
                break
            node = child
        else:
            node[last] = copy.deepcopy(item)
    return out, problems


def _owner(key: str, names: Sequence[str]) -> str | None:
    """The overridden key a problem at ``key`` comes from (the key itself, a table above or below it)."""
    for name in names:
        if key == name or key.startswith(name + ".") or name.startswith(key + "."):
            return name
    return None


def relabel(problems: Sequence[Problem], overrides: Sequence[Override],
            origin: Origin = "--set") -> list[Problem]:
    """Problems of overridden keys named by the override (``--set rover.speed_m_s=0.9: ...``)."""
    values = dict(overrides)
    out = []
    for key, message in problems:
        name = _owner(key, list(values))
        if name is not None:
            where = f"{_origin(origin, name)} {name}={show(values[name])}"
            out.append((where, f"{key}: {message}" if key != name else message))
        else:
            out.append((key, message))
    return out


def load(name_or_path: str | Path, overrides: Sequence[Override] = (), *, seed: int | None = None,
         mode: str | None = None, origin: Origin = "--set") -> Scenario:
    """A scenario (library name or file, its ``extends`` resolved) with the overrides, ``seed`` and ``mode``
    laid over it, checked as one file; ScenarioFileError naming the overridden keys that are wrong."""
    data, source = read_scenario(name_or_path)
    data, problems = apply(data, overrides, origin)
    if problems:
        raise ScenarioFileError(source, problems)
    try:
        return parse_scenario(data, source, seed=seed, mode=mode)
    except ScenarioFileError as exc:
        raise ScenarioFileError(source, relabel(exc.problems, overrides, origin)) from None
