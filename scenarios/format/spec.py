"""Table-driven validation: each config field carries one ``Spec`` that checks and normalises its value.

A config dataclass declares its fields with the helpers below (``number``, ``integer``, ``choice``,
``flag``, ``text``, ``custom``...). The same specs serve two callers:

- the TOML loader, which collects every problem of a file (``check_table``) before building anything;
- ``Validated.__post_init__``, which refuses a config built in code with a bad value.

A problem is a ``(key_path, message)`` pair; the message says the bad value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimator.errors import ConfigError

Problem = tuple[str, str]
"""(key path such as ``rover.speed_m_s``, message)."""


class BadValueError(Exception):
    """Raised by a spec's check: the message says what is wrong and what is allowed.

    ``key`` names the entry inside the value (a key of a free-form table) when there is one.
    """

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key

    def where(self, path: str) -> str:
        """Key path of the problem under ``path``."""
        return join(path, self.key) if self.key else path


def show(value: Any) -> str:
    """Short readable form of a value as it appeared in the file."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def type_name(value: Any) -> str:
    """TOML-ish name of a value's type."""
    names = {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
             tuple: "array", dict: "table"}
    return names.get(type(value), type(value).__name__)


def is_number(value: Any) -> bool:
    """True for an int or float (numpy scalars included) that is not a bool."""
    if isinstance(value, bool | np.bool_):
        return False
    return isinstance(value, int | float | np.integer | np.floating)


@dataclass(frozen=True)
class Spec:
    """How to check one field: ``check(value)`` returns the normalised value or raises BadValueError."""

    check: Callable[[Any], Any]
    required: bool = False


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    parts = []
    if lo is not None:
        parts.append(f"{lo:g} {'<' if lo_open else '<='} ")
    parts.append("value")
    if hi is not None:
        parts.append(f" {'<' if hi_open else '<='} {hi:g}")
    return "".join(parts)


def check_number(value: Any, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, hi_open: bool = False) -> float:
    """A finite float within the range; ints are accepted, bools and strings are not."""
    if not is_number(value):
        raise BadValueError(f"expected a number, got {type_name(value)} {show(value)}")
    number = float(value)
    allowed = _range_text(lo, hi, lo_open, hi_open)
    if not math.isfinite(number):
        raise BadValueError(f"{show(value)} is not finite; allowed {allowed}")
    too_low = lo is not None and (number <= lo if lo_open else number < lo)
    too_high = hi is not None and (number >= hi if hi_open else number > hi)
    if too_low or too_high:
        raise BadValueError(f"{show(value)} is out of range; allowed {allowed}")
    return number


def check_integer(value: Any, lo: int | None = None, hi: int | None = None) -> int:
    """An integer (not a float, not a bool) within the range."""
    if not is_number(value) or isinstance(value, float | np.floating):
        raise BadValueError(f"expected an integer, got {type_name(value)} {show(value)}")
    number = int(value)
    if (lo is not None and number < lo) or (hi is not None and number > hi):
        raise BadValueError(f"{number} is out of range; allowed {_range_text(lo, hi, False, False)}")
    return number


def _field(default: Any, check: Callable[[Any], Any], doc: str) -> Any:
    spec = Spec(check=check, required=default is dataclasses.MISSING)
    metadata = {"spec": spec, "doc": doc}
    if type(default).__hash__ is None:  # unhashable defaults (tables) go through a factory
        return field(default_factory=lambda: check(default), metadata=metadata)
    return field(default=default, metadata=metadata)


REQUIRED: Any = dataclasses.MISSING
"""Default marking a field the file must give."""


def number(default: Any = REQUIRED, lo: float | None = None, hi: float | None = None, *,
           lo_open: bool = False, hi_open: bool = False, doc: str = "") -> Any:
    """A float field with an optional (open or closed) range."""
    return _field(default, lambda v: check_number(v, lo, hi, lo_open, hi_open), doc)


def integer(default: Any = REQUIRED, lo: int | None = None, hi: int | None = None, *,
            optional: bool = False, doc: str = "") -> Any:
    """An integer field; ``optional`` also accepts None (meaning: derive it)."""
    def check(value: Any) -> int | None:
        if optional and value is None:
            return None
        return check_integer(value, lo, hi)
    return _field(default, check, doc)


def choice(default: Any, choices: Sequence[str], *, doc: str = "") -> Any:
    """A string field that must be one of ``choices``."""
    def check(value: Any) -> str:
        if not isinstance(value, str) or value not in choices:
            allowed = ", ".join(repr(c) for c in choices)
            raise BadValueError(f"{show(value)} is not a valid choice; allowed: {allowed}")
        return value
    return _field(default, check, doc)


def flag(default: Any = REQUIRED, *, doc: str = "") -> Any:
    """A boolean field (true/false, not 0/1)."""
    def check(value: Any) -> bool:
        if not isinstance(value, bool):
            raise BadValueError(f"expected a boolean (true or false), got {type_name(value)} {show(value)}")
        return value
    return _field(default, check, doc)


def text(default: Any = REQUIRED, *, nonempty: bool = False, doc: str = "") -> Any:
    """A string field; ``nonempty`` refuses an empty string."""
    def check(value: Any) -> str:
        if not isinstance(value, str):
            raise BadValueError(f"expected a string, got {type_name(value)} {show(value)}")
        if nonempty and not value.strip():
            raise BadValueError(f"{show(value)} must not be empty")
        return value
    return _field(default, check, doc)


def custom(default: Any, check: Callable[[Any], Any], *, doc: str = "") -> Any:
    """A field checked by a function that returns the normalised value or raises ``BadValueError``."""
    return _field(default, check, doc)


def field_specs(cls: type) -> dict[str, Spec]:
    """The specs of a config class, in declaration order."""
    return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls) if f.metadata.get("spec")}


def join(path: str, key: str) -> str:
    """Key path ``path.key`` (or ``key`` at top level)."""
    return f"{path}.{key}" if path else key


def check_table(cls: type, data: Any, path: str,
                names: Sequence[str] | None = None) -> tuple[dict[str, Any], list[Problem]]:
    """Check a TOML table against a config class (or some of its fields): kwargs and every problem."""
    specs = field_specs(cls)
    if names is not None:
        specs = {name: specs[name] for name in names}
    if not isinstance(data, Mapping):
        return {}, [(path, f"expected a table, got {type_name(data)} {show(data)}")]
    problems: list[Problem] = []
    values: dict[str, Any] = {}
    valid = ", ".join(specs)
    for key in data:
        if key not in specs:
            problems.append((join(path, key), f"unknown key; valid keys: {valid}"))
    for name, spec in specs.items():
        if name not in data:
            if spec.required:
                problems.append((join(path, name), "missing required key"))
            continue
        try:
            values[name] = spec.check(data[name])
        except BadValueError as exc:
            problems.append((exc.where(join(path, name)), str(exc)))
    if not problems:
        relate = getattr(cls, "relations", None)
        if relate is not None:
            problems += [(join(path, key), msg) for key, msg in relate(values)]
    return values, problems


def format_problems(source: str, problems: Sequence[Problem]) -> str:
    """One message for all problems: a header naming the source, then ``source: key: message`` lines."""
    count = f"{len(problems)} problem{'s' if len(problems) != 1 else ''}"
    lines = [f"{source}: {count}; nothing was run"]
    lines += [f"  {source}: {key}: {msg}" for key, msg in problems]
    return "\n".join(lines)


class Validated:
    """Mixin for frozen config dataclasses: checks and normalises every field on construction."""

    def __post_init__(self) -> None:
        """Check every field by its spec (and the class's ``relations``); raise one ConfigError."""
        problems: list[Problem] = []
        values: dict[str, Any] = {}
        for name, spec in field_specs(type(self)).items():
            try:
                values[name] = spec.check(getattr(self, name))
            except BadValueError as exc:
                problems.append((exc.where(name), str(exc)))
        relate = getattr(type(self), "relations", None)
        if not problems and relate is not None:
            problems += list(relate(values))
        if problems:
            raise ConfigError(format_problems(type(self).__name__, problems))
        for name, value in values.items():
            object.__setattr__(self, name, value)
