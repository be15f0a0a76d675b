"""One way to validate a config: each dataclass field carries a ``Spec`` that checks and normalises its value.

A config dataclass declares its fields with the helpers below (``number``, ``integer``, ``choice``,
``flag``, ``text``, ``numbers``, ``instance``, ``custom``...) and its cross-field rules in a static
``relations(values)``. The same specs serve three callers:

- a TOML loader, which collects every problem of a file (``check_table``) before building anything;
- ``Validated.__post_init__``, which refuses a config built in code with a bad value;
- ``table_schema``, which writes the declarations as a JSON Schema (for editors and the docs).

A problem is a ``(key_path, message)`` pair; the message says the bad value and what is allowed, and
``format_problems`` puts them in the one shape every config error has: ``source: key: message``, the
source being the file or, for a config built in code, the class (the table). Every config dataclass of
the project uses it: the onboard config, the pipeline and slip stage, the bench's world and terrain,
the emulators' device set, the scenario and campaign formats, the GSE's trend.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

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


MAX_TOML_DEPTH = 32
"""Deepest nesting of tables, arrays and dotted key parts a config file may have (the project's use 4)."""
_KEY_PART = r"""(?:[\w-]++|"[^"\n]*+"|'[^'\n]*+')[ \t]*+\.[ \t]*+"""
_DOTTED_KEY = re.compile(r"""(?<![\w"'.-])""" + f"(?:{_KEY_PART}){{{MAX_TOML_DEPTH}}}")
"""A key of more than MAX_TOML_DEPTH parts (text such as a quoted ``"a.b.c..."`` is no key; a string of 33
dotted words after a space would be refused as one)."""


def loads_toml(text: str) -> dict[str, Any]:
    """``tomllib.loads`` bounded: a dotted key of more than MAX_TOML_DEPTH parts (tomllib takes time in
    their square), or values nested deeper (its recursion, and every walk after it), raise
    ``tomllib.TOMLDecodeError`` like any syntax error, never RecursionError or a stall."""
    if _DOTTED_KEY.search(text):
        raise tomllib.TOMLDecodeError(f"a dotted key of more than {MAX_TOML_DEPTH} parts")
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise tomllib.TOMLDecodeError(f"arrays or tables nested more than {MAX_TOML_DEPTH} deep") from None
    level: list[Any] = [data]
    for _ in range(MAX_TOML_DEPTH + 1):
        level = [v for item in level for v in (item.values() if isinstance(item, dict) else item)
                 if isinstance(v, dict | list)]
    if level:
        raise tomllib.TOMLDecodeError(f"arrays or tables nested more than {MAX_TOML_DEPTH} deep")
    return data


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
    schema: Mapping[str, Any] = field(default_factory=dict)
    """The field as a JSON Schema fragment (type, range, choices, default, description)."""


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is None and hi is None:
        return "any finite number"
    parts = []
    if lo is not None:
        parts.append(f"{lo:g} {'<' if lo_open else '<='} ")
    parts.append("value")
    if hi is not None:
        parts.append(f" {'<' if hi_open else '<='} {hi:g}")
    return "".join(parts)


def _range_schema(lo: float | None, hi: float | None, lo_open: bool = False,
                  hi_open: bool = False) -> dict[str, float]:
    out: dict[str, float] = {}
    if lo is not None:
        out["exclusiveMinimum" if lo_open else "minimum"] = lo
    if hi is not None:
        out["exclusiveMaximum" if hi_open else "maximum"] = hi
    return out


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


def check_numbers(value: Any, count: int, lo: float | None = None, hi: float | None = None,
                  lo_open: bool = False, hi_open: bool = False) -> tuple[float, ...]:
    """An array of ``count`` finite numbers, each within the range, as a tuple of floats."""
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray) or len(value) != count:
        raise BadValueError(f"expected an array of {count} numbers, got {type_name(value)} {show(value)}")
    try:
        return tuple(check_number(v, lo, hi, lo_open, hi_open) for v in value)
    except BadValueError as exc:
        raise BadValueError(f"{show(value)}: {exc}") from None


def _json_default(value: Any) -> Any:
    """The default as JSON would hold it (tuples as arrays), or None when it has no JSON form."""
    if isinstance(value, Mapping):
        return {k: _json_default(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_default(v) for v in value]
    return value if value is None or isinstance(value, bool | int | float | str) else None


def _field(default: Any, check: Callable[[Any], Any], doc: str, schema: Mapping[str, Any]) -> Any:
    fragment = dict(schema)
    if doc:
        fragment["description"] = doc
    if default is not dataclasses.MISSING and _json_default(default) is not None:
        fragment["default"] = _json_default(default)
    spec = Spec(check=check, required=default is dataclasses.MISSING, schema=fragment)
    metadata = {"spec": spec, "doc": doc}
    if type(default).__hash__ is None:  # unhashable defaults (tables) go through a factory
        return field(default_factory=lambda: check(default), metadata=metadata)
    return field(default=default, metadata=metadata)


REQUIRED: Any = dataclasses.MISSING
"""Default marking a field the file must give."""


def number(default: Any = REQUIRED, lo: float | None = None, hi: float | None = None, *,
           lo_open: bool = False, hi_open: bool = False, optional: bool = False, doc: str = "") -> Any:
    """A float field with an optional (open or closed) range; ``optional`` also accepts None (off)."""
    def check(value: Any) -> float | None:
        if optional and value is None:
            return None
        return check_number(value, lo, hi, lo_open, hi_open)
    return _field(default, check, doc, {"type": "number", **_range_schema(lo, hi, lo_open, hi_open)})


def integer(default: Any = REQUIRED, lo: int | None = None, hi: int | None = None, *,
            optional: bool = False, doc: str = "") -> Any:
    """An integer field; ``optional`` also accepts None (meaning: derive it)."""
    def check(value: Any) -> int | None:
        if optional and value is None:
            return None
        return check_integer(value, lo, hi)
    return _field(default, check, doc, {"type": "integer", **_range_schema(lo, hi)})


def choice(default: Any, choices: Sequence[str], *, doc: str = "") -> Any:
    """A string field that must be one of ``choices``."""
    def check(value: Any) -> str:
        if not isinstance(value, str) or value not in choices:
            allowed = ", ".join(repr(c) for c in choices)
            raise BadValueError(f"{show(value)} is not a valid choice; allowed: {allowed}")
        return value
    return _field(default, check, doc, {"enum": list(choices)})


def check_flag(value: Any) -> bool:
    """A boolean (true/false; not 0/1, not the string "false")."""
    if not isinstance(value, bool):
        raise BadValueError(f"expected a boolean (true or false), got {type_name(value)} {show(value)}")
    return value


def flag(default: Any = REQUIRED, *, doc: str = "") -> Any:
    """A boolean field (true/false, not 0/1, not a string)."""
    return _field(default, check_flag, doc, {"type": "boolean"})


def text(default: Any = REQUIRED, *, nonempty: bool = False, doc: str = "") -> Any:
    """A string field; ``nonempty`` refuses an empty (or blank) string."""
    def check(value: Any) -> str:
        if not isinstance(value, str):
            raise BadValueError(f"expected a string, got {type_name(value)} {show(value)}")
        if nonempty and not value.strip():
            raise BadValueError(f"{show(value)} is not allowed; allowed: a non-empty string")
        return value
    return _field(default, check, doc, {"type": "string", **({"pattern": r"\S"} if nonempty else {})})


def numbers(default: Any = REQUIRED, count: int = 2, lo: float | None = None, hi: float | None = None, *,
            lo_open: bool = False, hi_open: bool = False, doc: str = "") -> Any:
    """A fixed-length array of floats (a pair, a 3-vector), each within the range; held as a tuple."""
    item = {"type": "number", **_range_schema(lo, hi, lo_open, hi_open)}
    return _field(default, lambda v: check_numbers(v, count, lo, hi, lo_open, hi_open), doc,
                  {"type": "array", "items": item, "minItems": count, "maxItems": count})


def instance(default: Any, cls: type | tuple[type, ...], *, optional: bool = False, doc: str = "") -> Any:
    """A field holding an object built in code (a sub-config, a geometry); ``optional`` also accepts None."""
    kinds = cls if isinstance(cls, tuple) else (cls,)
    allowed = " or ".join([k.__name__ for k in kinds] + (["None"] if optional else []))

    def check(value: Any) -> Any:
        if (optional and value is None) or isinstance(value, kinds):
            return value
        raise BadValueError(f"{show(value)} is not allowed; allowed: a {allowed}")
    return _field(default, check, doc, {})


def custom(default: Any, check: Callable[[Any], Any], *, schema: Mapping[str, Any] | None = None,
           doc: str = "") -> Any:
    """A field checked by a function that returns the normalised value or raises ``BadValueError``."""
    return _field(default, check, doc, schema or {})


def number_pair(lo: float, hi: float) -> tuple[Callable[[Any], tuple[float, float]], dict[str, Any]]:
    """Check and schema of a (min, max) pair within lo..hi with min <= max."""
    def check(value: Any) -> tuple[float, float]:
        if not isinstance(value, list | tuple) or len(value) != 2:
            raise BadValueError(f"{show(value)}: expected an array [min, max] of two numbers")
        a, b = (check_number(v, lo, hi) for v in value)
        if a > b:
            raise BadValueError(f"{show(value)}: expected min <= max")
        return (a, b)
    item = {"type": "number", **_range_schema(lo, hi)}
    return check, {"type": "array", "items": item, "minItems": 2, "maxItems": 2}


def section(cls: type, *, required: bool = False, doc: str = "") -> Any:
    """A field holding a sub-config (one TOML table of its own), built by default from its defaults."""
    def check(value: Any) -> Any:
        if not isinstance(value, cls):
            raise BadValueError(f"expected a {cls.__name__}, got {show(value)}")
        return value
    spec = Spec(check=check, required=required, schema={})
    metadata = {"spec": spec, "doc": doc, "section": cls}
    if required:
        return field(metadata=metadata)
    return field(default_factory=cls, metadata=metadata)


def sections(cls: type) -> dict[str, type]:
    """The sub-config fields of a config class by name."""
    return {f.name: f.metadata["section"] for f in dataclasses.fields(cls) if "section" in f.metadata}


def field_specs(cls: type) -> dict[str, Spec]:
    """The specs of a config class, in declaration order."""
    return dict(_specs(cls))


@functools.cache
def _specs(cls: type) -> tuple[tuple[str, Spec], ...]:
    """The specs of a class, read once (configs are built in loops: one Region per call of ``expanded``)."""
    return tuple((f.name, f.metadata["spec"]) for f in dataclasses.fields(cls) if f.metadata.get("spec"))


def same_as(cls: type, name: str) -> Any:
    """A field declared exactly as ``cls.name`` (same check, default and doc): one declaration, two tables."""
    source = next(f for f in dataclasses.fields(cls) if f.name == name)
    if source.default_factory is not dataclasses.MISSING:
        return field(default_factory=source.default_factory, metadata=source.metadata)
    return field(default=source.default, metadata=source.metadata)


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
    valid = ", ".join(specs) or "none"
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
        problems += [(join(path, key), msg) for key, msg in relations_of(cls, values)]
    return values, problems


def check_tables(cls: type, items: Any, path: str) -> tuple[list[Any], list[Problem]]:
    """Check an array of tables (``[[path]]``) against a config class: the objects built from the good
    ones, in order, and every problem (``path[i].key: message``)."""
    if not isinstance(items, list):
        return [], [(path, f"expected an array of tables [[{path}]], got {type_name(items)} {show(items)}")]
    built: list[Any] = []
    problems: list[Problem] = []
    for i, item in enumerate(items):
        values, found = check_table(cls, item, f"{path}[{i}]")
        problems += found
        if not found:
            built.append(cls(**values))
    return built, problems


def relations_of(cls: type, values: Mapping[str, Any]) -> list[Problem]:
    """Cross-field problems by the class's ``relations(values)`` (the defaults filled in)."""
    relate = getattr(cls, "relations", None)
    if relate is None:
        return []
    return list(relate({**_defaults(cls), **values}))


def _defaults(cls: type) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def checked(source: str, key: str, value: Any, check: Callable[[Any], Any]) -> Any:
    """``check(value)`` for a setting given outside a config class (a CLI option, an operator's entry).

    A refused value raises one ConfigError in the shape of every other: ``source: key: message``.
    """
    try:
        return check(value)
    except BadValueError as exc:
        raise ConfigError(format_problems(source, [(exc.where(key), str(exc))])) from None


def format_problems(source: str, problems: Sequence[Problem]) -> str:
    """One message for all problems: a header naming the source, then ``source: key: message`` lines."""
    count = f"{len(problems)} problem{'s' if len(problems) != 1 else ''}"
    lines = [f"{source}: {count}; nothing was run"]
    lines += [f"  {source}: {key}: {msg}" for key, msg in problems]
    return "\n".join(lines)


def table_schema(cls: type, names: Sequence[str] | None = None, doc: str = "") -> dict[str, Any]:
    """The JSON Schema of one TOML table of a config class: its keys, no others."""
    specs = field_specs(cls)
    if names is not None:
        specs = {name: specs[name] for name in names}
    lines = (cls.__doc__ or "").strip().splitlines()
    out: dict[str, Any] = {"type": "object", "description": doc or (lines[0] if lines else cls.__name__),
                           "properties": {name: dict(spec.schema) for name, spec in specs.items()},
                           "additionalProperties": False}
    required = [name for name, spec in specs.items() if spec.required]
    if required:
        out["required"] = required
    return out


class Validated:
    """Mixin for frozen config dataclasses: checks and normalises every field on construction."""

    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]  # every user is a dataclass

    def __post_init__(self) -> None:
        """Check every field by its spec (and the class's ``relations``); raise one ConfigError."""
        problems: list[Problem] = []
        values: dict[str, Any] = {}
        cls: type = type(self)
        for name, spec in _specs(cls):
            try:
                values[name] = spec.check(getattr(self, name))
            except BadValueError as exc:
                problems.append((exc.where(name), str(exc)))
        if not problems:
            problems += relations_of(type(self), {f.name: getattr(self, f.name)
                                                  for f in dataclasses.fields(self)} | values)
        if problems:
            raise ConfigError(format_problems(type(self).__name__, problems))
        for name, value in values.items():
            object.__setattr__(self, name, value)
