"""A criterion as the report shows it: its measured value with the unit, its limit, and by how much a
failed one missed (the unit is read from the metric's name: ``_mm``, ``_s``, ``_deg`` ...)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

UNITS = (("_mm", "mm"), ("_m_s", "m/s"), ("_mps", "m/s"), ("_deg", "deg"), ("_rad", "rad"), ("_ms", "ms"),
         ("_s", "s"), ("_m", "m"), ("_kib", "KiB"), ("_hz", "Hz"), ("_n", "N"))
"""Metric name suffix -> unit (the project's convention: units in names where not SI)."""


def unit_of(metric: str) -> str:
    """The unit of a metric from its name (empty for counts and ratios)."""
    for suffix, unit in UNITS:
        if metric.endswith(suffix):
            return unit
    return ""


def number(value: Any, digits: int = 4) -> str:
    """A number in ``digits`` significant digits (``no value`` for None and NaN)."""
    if value is None or isinstance(value, bool):
        return "no value" if value is None else str(value)
    try:
        x = float(value)
    except (TypeError, ValueError):
        return str(value)
    if math.isnan(x):
        return "no value"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def with_unit(value: Any, unit: str) -> str:
    """A value and its unit (``18.41 mm``)."""
    text = number(value)
    return f"{text} {unit}" if unit and text not in ("no value",) else text


@dataclass(frozen=True)
class Shown:
    """One criterion in words: text, metric, measured, limit, verdict and how far it is from the limit."""

    text: str
    metric: str
    passed: bool
    measured: str
    limit: str
    miss: str
    note: str
    value: float | None
    unit: str


def limit_of(op: str, threshold: Any, unit: str) -> str:
    """``<= 25 mm``, ``within [9, 10.2] deg``."""
    suffix = f" {unit}" if unit else ""
    if isinstance(threshold, list | tuple) and len(threshold) == 2:
        return f"{op} [{number(threshold[0])}, {number(threshold[1])}]{suffix}"
    return f"{op} {number(threshold)}{suffix}"


def miss_of(value: float | None, op: str, threshold: Any, unit: str) -> str:
    """How far a measured value is on the wrong side of its limit (empty when it is on the right one)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "not measured"
    suffix = f" {unit}" if unit else ""
    if isinstance(threshold, list | tuple) and len(threshold) == 2:
        lo, hi = float(threshold[0]), float(threshold[1])
        if value < lo:
            return f"{number(lo - value)}{suffix} below the lower limit {number(lo)}"
        if value > hi:
            return f"{number(value - hi)}{suffix} above the upper limit {number(hi)}"
        return ""
    limit = float(threshold)
    gap = value - limit
    relative = f" ({abs(gap) / abs(limit) * 100:.0f} % of the limit)" if limit and math.isfinite(gap) else ""
    if op in ("<", "<=") and (gap > 0 or (op == "<" and gap == 0)):
        return f"{number(gap)}{suffix} over{relative}"
    if op in (">", ">=") and (gap < 0 or (op == ">" and gap == 0)):
        return f"{number(-gap)}{suffix} short{relative}"
    if op == "==" and not math.isclose(value, limit, rel_tol=1e-9, abs_tol=1e-12):
        return f"off by {number(abs(gap))}{suffix}"
    return ""


def shown(criterion: Mapping[str, Any]) -> Shown:
    """A result.json criterion as the report shows it."""
    metric = str(criterion.get("metric", ""))
    unit = unit_of(metric)
    raw = criterion.get("value")
    value = float(raw) if isinstance(raw, int | float) and not isinstance(raw, bool) else None
    op, threshold = str(criterion.get("op", "")), criterion.get("threshold")
    passed = bool(criterion.get("passed"))
    miss = "" if passed else (miss_of(value, op, threshold, unit) or "failed")
    return Shown(text=str(criterion.get("text", metric)), metric=metric, passed=passed,
                 measured=with_unit(value, unit), limit=limit_of(op, threshold, unit), miss=miss,
                 note=str(criterion.get("note") or ""), value=value, unit=unit)
