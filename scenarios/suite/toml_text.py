"""TOML text written back out: a scenario as every value it resolved to (defaults filled in), and values.

``scenario_toml(scenario)`` loads back (``scenarios.format.loader.loads_scenario``) as an equal scenario;
it is what a run's provenance records and hashes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Mapping
from typing import Any

from estimator.errors import ConfigError
from scenarios.format.schema import SCENARIO_KEYS, Scenario

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def key(name: str) -> str:
    """A TOML key: bare when it can be, else quoted."""
    return name if _BARE_KEY.match(name) else json.dumps(name)


def value(item: Any) -> str:
    """One TOML value, inline (arrays and tables too)."""
    if isinstance(item, bool):
        return "true" if item else "false"
    if isinstance(item, int):
        return str(item)
    if isinstance(item, float):
        if math.isnan(item):
            return "nan"
        if math.isinf(item):
            return "inf" if item > 0 else "-inf"
        return repr(item)
    if isinstance(item, str):
        return json.dumps(item, ensure_ascii=False)
    if isinstance(item, list | tuple):
        return "[" + ", ".join(value(v) for v in item) + "]"
    if isinstance(item, Mapping):
        return "{" + ", ".join(f"{key(str(k))} = {value(v)}" for k, v in item.items()) + "}"
    raise ConfigError(f"cannot write {item!r} as a TOML value")


def _is_table_array(item: Any) -> bool:
    return isinstance(item, list | tuple) and bool(item) and all(isinstance(v, Mapping) for v in item)


def _table(lines: list[str], path: str, table: Mapping[str, Any]) -> None:
    """Write ``table``'s plain keys, then its sub-tables and arrays of tables under ``path``."""
    nested = {k: v for k, v in table.items() if isinstance(v, Mapping) or _is_table_array(v)}
    lines += [f"{key(k)} = {value(v)}" for k, v in table.items() if k not in nested]
    for name, item in nested.items():
        full = f"{path}.{key(name)}" if path else key(name)
        if isinstance(item, Mapping):
            lines += ["", f"[{full}]"]
            _table(lines, full, item)
        else:
            for entry in item:
                lines += ["", f"[[{full}]]"]
                _table(lines, full, entry)


def dumps(document: Mapping[str, Any]) -> str:
    """A TOML document: top-level keys first, then tables, then arrays of tables."""
    lines: list[str] = []
    _table(lines, "", document)
    return "\n".join(lines).lstrip("\n") + "\n"


def plain(item: Any) -> Any:
    """A config value as TOML data: dataclasses as tables (None fields left out), tuples as arrays."""
    if dataclasses.is_dataclass(item) and not isinstance(item, type):
        return {f.name: plain(getattr(item, f.name)) for f in dataclasses.fields(item)
                if f.init and f.compare and getattr(item, f.name) is not None}
    if isinstance(item, Mapping):
        return {str(k): plain(v) for k, v in item.items() if v is not None}
    if isinstance(item, list | tuple):
        return [plain(v) for v in item]
    return item


def scenario_data(scenario: Scenario) -> dict[str, Any]:
    """The scenario as a TOML document: [scenario] keys, one table per section, then arrays of tables."""
    fields = plain(scenario)
    data: dict[str, Any] = {"scenario": {k: fields.pop(k) for k in SCENARIO_KEYS if k in fields}}
    return {**data, **fields}


def scenario_toml(scenario: Scenario) -> str:
    """The resolved scenario as TOML text (loads back as an equal scenario)."""
    return dumps(scenario_data(scenario))
