"""Scheduled ground commands: the ``[[commands]]`` of a scenario file, each one validated.

A HIL run sends each command to the onboard at its time, as a ground tool sends one: encoded and signed
with the run's command key (estimator.protocols.telemetry.commands), through the run's command relay
(where a link fault such as ``link.uplink_delay`` acts on it), and matches the onboard's
``command_reply`` to it (scenarios.runners.link_commands). ``at_s`` counts from the same origin as a
fault's ``start_s``: the onboard's first command, in simulated seconds. The commands and their fields
are those of the interface document (docs/telemetry.md: ``ack_alarm``, ``stop_wheels``, ``resume``,
``set_scanning``, ``new_reference``). Direct mode opens no command port: the schema refuses
``[[commands]]`` there.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from estimator.protocols.telemetry.definitions import TC_DEFS, Field
from estimator.validation import (
    REQUIRED,
    BadValueError,
    Problem,
    Validated,
    check_tables,
    choice,
    custom,
    number,
    show,
    text,
)

COMMANDS: Mapping[str, tuple[Field, ...]] = MappingProxyType({d.name: d.fields for d in TC_DEFS})
"""Every command a scenario may schedule, with its fields (the interface document's TC kinds)."""
_RANGES = {"u8": (0, 0xFF), "u16": (0, 0xFFFF), "u32": (0, 0xFFFF_FFFF)}
"""The integer types of command fields and their ranges."""


def field_range(f: Field) -> tuple[int, int]:
    """Allowed values of an integer command field: the document's bounds, else its type's."""
    lo, hi = _RANGES[f.type]
    return (int(f.bounds[0]), int(f.bounds[1])) if f.bounds is not None else (lo, hi)


def _fields_table(value: Any) -> Mapping[str, int]:
    """A table of integer field values (the command's own fields are checked in ``relations``)."""
    if not isinstance(value, Mapping):
        raise BadValueError(f"expected a table of the command's fields, e.g. {{ alarm_id = 65535 }}, got "
                            f"{show(value)}")
    for name, item in value.items():
        if isinstance(item, bool) or not isinstance(item, int):
            raise BadValueError(f"{name} = {show(item)}: expected an integer")
    return MappingProxyType(dict(value))


@dataclass(frozen=True)
class ScheduledCommand(Validated):
    """One ground command a HIL run sends, signed with the run's key, at its simulated time."""

    at_s: float = number(REQUIRED, 0.0, 3600.0,
                         doc="simulated seconds after the plan's origin (the onboard's first command), as a "
                             "fault's start_s")
    command: str = choice(REQUIRED, tuple(COMMANDS), doc="the command's name (docs/telemetry.md)")
    fields: Mapping[str, int] = custom(MappingProxyType({}), _fields_table,
                                       schema={"type": "object", "additionalProperties": {"type": "integer"}},
                                       doc="the command's fields, e.g. { alarm_id = 65535 } for ack_alarm")
    note: str = text("", doc="free text shown with the command in the result")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The fields are exactly the command's, each within its type's range."""
        name, given = values["command"], dict(values["fields"])
        wanted = {f.name: f for f in COMMANDS[name]}
        allowed = ", ".join(wanted) or "none"
        problems: list[Problem] = [(f"fields.{k}", f"unknown field of {name}; allowed: {allowed}")
                                   for k in given if k not in wanted]
        for key, f in wanted.items():
            lo, hi = field_range(f)
            if key not in given:
                problems.append((f"fields.{key}", f"missing: {name} needs {key} (an integer {lo}..{hi})"))
            elif not lo <= given[key] <= hi:
                problems.append((f"fields.{key}", f"{show(given[key])} is outside {lo}..{hi} ({f.type}: "
                                                  f"{f.doc})"))
        return problems

    def as_dict(self) -> dict[str, Any]:
        """The command as a TOML/JSON table."""
        out: dict[str, Any] = {"at_s": self.at_s, "command": self.command, "fields": dict(self.fields)}
        return {**out, "note": self.note} if self.note else out


def parse_commands(items: Any, path: str = "commands") -> tuple[list[ScheduledCommand], list[Problem]]:
    """The ``[[commands]]`` array of a file: the commands and every problem (``commands[i].key: message``)."""
    return check_tables(ScheduledCommand, items, path)


def command_problems(commands: tuple[ScheduledCommand, ...], mode: str) -> list[Problem]:
    """A problem for each command the mode cannot send (every one outside HIL mode)."""
    if mode == "hil":
        return []
    return [(f"commands[{i}]", f"{cmd.command!r} at {cmd.at_s:g} s: a ground command goes to the onboard's "
                               f"command port through the run's link, which only mode = \"hil\" runs (this "
                               f"scenario's mode is {mode!r}: a direct run opens no command port)")
            for i, cmd in enumerate(commands)]

