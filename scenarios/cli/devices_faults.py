"""Faults for ``rover-bench devices``: a fault file (``--fault FILE``), one fault given inline on the control
port, and the commands of that port (scenarios/cli/devices_control.py serves them).

A fault file is TOML with a ``[[faults]]`` array, each table as in a scenario file (target, kind,
start_s and what its kind needs; firmware_sim/fault_plan.py). Its faults are placed when the plan is
armed (``--fault-origin``: the onboard's first command, or power-on). A fault injected on the control
port begins ``start_s`` after the moment it is injected. Link faults are refused: the devices command
has no telemetry link. Rate draws use the scenario's fault seed.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from estimator.validation import Problem, check_table, format_problems, loads_toml, show
from firmware_sim.fault_plan import FaultEvent, FaultPlan, parse_faults

FILE_KEYS = ("faults",)
"""The keys a fault file may hold."""
NOT_HERE = ("link",)
"""Fault targets the devices command has no part for (no telemetry link)."""


def devices_problems(faults: Sequence[FaultEvent], path: str,
                     wheels: Sequence[str] | None = None) -> list[Problem]:
    """What the devices command cannot do: a link fault, a wheel the rover does not have (``path``:
    ``faults`` names each ``faults[i]``, another path names them all)."""
    problems: list[Problem] = []
    for i, fault in enumerate(faults):
        where = f"{path}[{i}]" if path == "faults" else path
        if fault.target in NOT_HERE:
            problems.append((f"{where}.target", f"{fault.target!r}: {fault.name} acts on a run's telemetry "
                                                "link; rover-bench devices has none (use rover-bench run)"))
        if wheels is not None and fault.wheel is not None and fault.wheel not in wheels:
            problems.append((f"{where}.wheel", f"{fault.wheel!r} is not a wheel of this rover; allowed: "
                                               f"{', '.join(wheels)}"))
    return problems


def load_fault_file(path: Path) -> list[FaultEvent]:
    """The faults of a fault file; ConfigError naming ``FILE: faults[i].key: message`` for each problem."""
    try:
        data = loads_toml(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"--fault {path}: cannot read: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not a TOML file: {exc}") from None
    problems: list[Problem] = [(key, f"unknown key; valid keys: {', '.join(FILE_KEYS)}")
                               for key in data if key not in FILE_KEYS]
    if "faults" not in data:
        problems.append(("faults", "missing: a fault file holds a [[faults]] array of tables"))
    faults, found = parse_faults(data.get("faults", []))
    problems += found
    if not found:
        problems += devices_problems(faults, "faults")  # every fault valid: faults[i] is the file's i-th
    if problems:
        raise ConfigError(format_problems(str(path), problems))
    return faults


def parse_inline(text: str) -> Any:
    """One fault's table from a JSON object or a TOML inline table (ValueError saying why not)."""
    text = text.strip()
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        pass
    try:
        return loads_toml(f"fault = {text}")["fault"]
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"not a JSON object or a TOML inline table: {exc}") from None


COMMANDS = "fault {table}, faults, time, origin, help"


class ControlCommands:
    """The control port's commands on one plan: one line in, one line out."""

    def __init__(self, plan: FaultPlan, now_s: Callable[[], float], wheels: Sequence[str] = ()) -> None:
        self.plan, self.now_s, self.wheels = plan, now_s, tuple(wheels)

    def __call__(self, line: str) -> str | None:
        """The answer to one command line (None for a blank line)."""
        word, _, rest = line.strip().partition(" ")
        if not word:
            return None
        handler = {"fault": self.fault, "faults": self.faults, "time": self.time, "origin": self.origin,
                   "help": self.help}.get(word)
        if handler is None:
            return f"error: unknown command {show(word)}; commands: {COMMANDS}"
        return handler(rest)

    def fault(self, rest: str) -> str:
        """Inject one fault: it begins start_s after now."""
        if not rest.strip():
            return "error: fault: give one fault as a JSON object or a TOML inline table"
        try:
            table = parse_inline(rest)
        except ValueError as exc:
            return f"error: fault: {exc}"
        values, problems = check_table(FaultEvent, table, "fault")
        event = FaultEvent(**values) if not problems else None
        if event is not None:
            problems = devices_problems([event], "fault", self.wheels)
        if problems or event is None:
            return "error: " + "; ".join(f"{key}: {msg}" for key, msg in problems)
        placed = self.plan.inject(event, self.now_s())
        return f"ok index {placed.index} begins at {placed.begin_s:.3f}"

    def faults(self, rest: str) -> str:
        """The plan's report: every placed fault with what it did."""
        return json.dumps(self.plan.report())

    def time(self, rest: str) -> str:
        """The simulated time now, in seconds."""
        return f"{self.now_s():.6f}"

    def origin(self, rest: str) -> str:
        """When the plan was armed (simulated s), or that it waits for its origin."""
        origin = self.plan.origin_s
        if origin is None:
            return "origin none (the file's faults wait for the onboard's first command)"
        return f"origin {origin:.6f}"

    def help(self, rest: str) -> str:
        """The commands."""
        return f"commands: {COMMANDS}"
