"""Value checkers of the scenario schema for structured fields (tables, arrays of pairs, vectors)."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from estimator.validation import BadValueError, check_number, show


def table(value: Any) -> Mapping[str, Any]:
    """A table whose keys another declaration checks (``[terrain.params]``: by the terrain kind)."""
    if not isinstance(value, Mapping):
        raise BadValueError(f"expected a table, got {show(value)}")
    return MappingProxyType(dict(value))


TABLE_SCHEMA = {"type": "object"}
"""JSON Schema of ``table`` (its keys are declared elsewhere)."""


def slip_profile(value: Any) -> tuple[tuple[float, float], ...]:
    """Array of [t_s, s] pairs: t_s >= 0 strictly increasing, 0 <= s <= 1."""
    if not isinstance(value, list | tuple):
        raise BadValueError(f"expected an array of [t_s, s] pairs, got {show(value)}")
    pairs: list[tuple[float, float]] = []
    for i, item in enumerate(value):
        if not isinstance(item, list | tuple) or len(item) != 2:
            raise BadValueError(f"entry {i} {show(item)}: expected a pair [t_s, s]")
        try:
            t_s = check_number(item[0], 0.0)
            s = check_number(item[1], 0.0, 1.0)
        except BadValueError as exc:
            raise BadValueError(f"entry {i} {show(item)}: {exc} (t_s >= 0, 0 <= s <= 1)") from None
        if pairs and t_s <= pairs[-1][0]:
            raise BadValueError(f"entry {i} {show(item)}: t_s {t_s:g} does not follow {pairs[-1][0]:g}; "
                      "t_s must increase strictly")
        pairs.append((t_s, s))
    return tuple(pairs)


def bias_vector(value: Any) -> tuple[float, float, float]:
    """[roll, pitch, yaw] in degrees, each within +-10."""
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise BadValueError(f"{show(value)}: expected an array [roll, pitch, yaw] of three numbers (deg)")
    roll, pitch, yaw = (check_number(v, -10.0, 10.0) for v in value)
    return (roll, pitch, yaw)


SLIP_PROFILE_SCHEMA = {"type": "array", "items": {
    "type": "array", "prefixItems": [{"type": "number", "minimum": 0.0},
                                     {"type": "number", "minimum": 0.0, "maximum": 1.0}],
    "minItems": 2, "maxItems": 2}}
"""JSON Schema of ``slip_profile`` (the strict increase of t_s is checked by the loader only)."""
BIAS_SCHEMA = {"type": "array", "items": {"type": "number", "minimum": -10.0, "maximum": 10.0},
               "minItems": 3, "maxItems": 3}
"""JSON Schema of ``bias_vector``."""
