"""Scenario criteria: predicates on a run's metrics whose readable text is the failure message."""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimator.validation import (
    REQUIRED,
    BadValueError,
    Problem,
    Validated,
    check_number,
    choice,
    custom,
    is_number,
    show,
    text,
)
from scenarios.format.metrics import CRITERION_METRICS, METRICS

OPS: dict[str, Callable[[float, float], bool]] = {
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
    "==": lambda a, b: math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12),
}
"""Comparison operators by name; ``within`` (lo <= value <= hi) is handled apart."""

OP_NAMES = (*OPS, "within")
"""Every operator a criterion may use."""


def _check_threshold(value: Any) -> float | tuple[float, float]:
    """A number, or an array [lo, hi] of two numbers (for ``within``)."""
    if isinstance(value, list | tuple):
        if len(value) != 2:
            raise BadValueError(f"{show(value)}: expected a number or an array [lo, hi] of two numbers")
        lo, hi = (check_number(v) for v in value)
        return (lo, hi)
    if not is_number(value):
        raise BadValueError(f"expected a number or an array [lo, hi] of two numbers, got {show(value)}")
    return check_number(value)


def describe(metric: str, op: str, threshold: float | tuple[float, float], of: str = "") -> str:
    """Readable form of a predicate, e.g. ``lines_lost == 0``, ``pitch_max_deg within [9.5, 11]`` or (a
    bound that is a multiple of another metric) ``warning_delay_m <= 1.3 x oracle_warning_delay_m``."""
    if of:
        return f"{metric} {op} {threshold:g} x {of}"
    if op == "within" and isinstance(threshold, tuple):
        return f"{metric} within [{threshold[0]:g}, {threshold[1]:g}]"
    return f"{metric} {op} {threshold:g}" if isinstance(threshold, float) else f"{metric} {op} {threshold}"


@dataclass(frozen=True)
class Criterion(Validated):
    """A predicate ``metric op value`` or ``metric op value x of``; ``text`` is what the report says.

    With ``of`` (another metric) the bound is that multiple of the same run's other metric. ``text`` is also
    the failure message.
    """

    metric: str = choice(REQUIRED, CRITERION_METRICS, doc="a metric a runner produces (format.metrics)")
    op: str = choice("<=", OP_NAMES, doc="comparison operator")
    value: float | tuple[float, float] = custom(0.0, _check_threshold, doc="threshold or [lo, hi]", schema={
        "oneOf": [{"type": "number"}, {"type": "array", "items": {"type": "number"}, "minItems": 2,
                                       "maxItems": 2}]})
    text: str = text("", doc="readable statement of what must hold (default: the predicate)")
    of: str = choice("", ("", *CRITERION_METRICS), doc="another metric: the bound is value x that metric of "
                                                        "the same run (empty: the bound is value)")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """Cross-field rules: ``within`` needs [lo, hi] with lo <= hi; other ops need one number."""
        op, value = values.get("op", "<="), values.get("value", 0.0)
        if values.get("of") and op == "within":
            return [("of", f"{values['of']!r}: a bound relative to another metric takes one factor, not "
                           "op 'within'")]
        if op == "within":
            if not isinstance(value, tuple):
                return [("value", f"{show(value)}: op 'within' needs an array [lo, hi]")]
            if value[0] > value[1]:
                return [("value", f"{show(list(value))}: op 'within' needs lo <= hi")]
        elif isinstance(value, tuple):
            return [("value", f"{show(list(value))}: op {op!r} needs a single number "
                              "(an array [lo, hi] is only for 'within')")]
        return []

    def __post_init__(self) -> None:
        """Validate, then fill the default text from the predicate."""
        super().__post_init__()
        if not self.text:
            object.__setattr__(self, "text", describe(self.metric, self.op, self.value, self.of))

    @property
    def predicate(self) -> str:
        """The predicate in readable form (``metric op value``, ``metric op value x of``)."""
        return describe(self.metric, self.op, self.value, self.of)

    @property
    def metrics(self) -> tuple[str, ...]:
        """The metrics this criterion reads: its own, and ``of`` when the bound is relative."""
        return (self.metric, self.of) if self.of else (self.metric,)

    def holds(self, measured: float, bound: float | None = None) -> bool:
        """True when the measured value satisfies the predicate (NaN never does); ``bound`` replaces the
        value (a relative criterion's value x the other metric)."""
        if math.isnan(measured):
            return False
        if self.op == "within":
            lo, hi = self.value  # type: ignore[misc]
            return lo <= measured <= hi
        limit = float(self.value) if bound is None else bound  # type: ignore[arg-type]
        return not math.isnan(limit) and bool(OPS[self.op](measured, limit))

    def evaluate(self, metrics: Mapping[str, Any]) -> CriterionResult:
        """Judge this criterion against a metrics dict; a missing, non-numeric or NaN metric fails.

        A metric the run names in ``metrics_unavailable`` (metric -> reason) fails as "not available",
        with that reason.
        """
        values: list[float] = []
        for name in self.metrics:
            measured, why = _read(name, metrics)
            if why:
                return self._result(False, measured if name == self.metric else None, why)
            values.append(measured)  # type: ignore[arg-type]
        if not self.of:
            return self._result(self.holds(values[0]), values[0], "")
        bound = float(self.value) * values[1]  # type: ignore[arg-type]
        return self._result(self.holds(values[0], bound), values[0], "", bound)

    def _result(self, passed: bool, measured: float | None, note: str,
                bound: float | None = None) -> CriterionResult:
        threshold = list(self.value) if isinstance(self.value, tuple) else self.value
        if self.of and isinstance(threshold, float):
            return CriterionResult(text=self.text, passed=passed, value=measured,
                                   threshold=math.nan if bound is None else bound, metric=self.metric,
                                   op=self.op, note=note, of=self.of, factor=threshold)
        return CriterionResult(text=self.text, passed=passed, value=measured, threshold=threshold,
                               metric=self.metric, op=self.op, note=note)


def _read(name: str, metrics: Mapping[str, Any]) -> tuple[float | None, str]:
    """A metric's number, or why there is none (missing, not available, not a number, NaN)."""
    unavailable = metrics.get("metrics_unavailable")
    if name not in metrics and isinstance(unavailable, Mapping) and name in unavailable:
        return None, f"metric {name!r} not available: {unavailable[name]}"
    if name not in metrics:
        known = ", ".join(sorted(metrics)) or "none"
        return None, f"metric {name!r} missing from the run's metrics (the run produced: {known})"
    raw = metrics[name]
    raw = int(raw) if isinstance(raw, bool | np.bool_) else raw
    if not is_number(raw):
        return None, f"metric {name!r} is not a number: {show(raw)}"
    measured = float(raw)
    if math.isnan(measured):
        what = METRICS[name].doc if name in METRICS else "?"
        return measured, f"metric {name!r} is NaN: the run had nothing to measure it on ({what})"
    return measured, ""


@dataclass(frozen=True)
class CriterionResult:
    """Verdict of one criterion: its text, pass/fail, the measured value and the threshold."""

    text: str
    passed: bool
    value: float | None
    threshold: float | list[float]
    metric: str
    op: str = ""
    note: str = ""
    of: str = ""
    """A relative criterion's other metric (``threshold`` is then factor x its value), else empty."""
    factor: float = math.nan
    """A relative criterion's factor."""

    @property
    def message(self) -> str:
        """The failure (or success) message: the criterion text with the measured value."""
        predicate = describe(self.metric, self.op, tuple(self.threshold)
                             if isinstance(self.threshold, list) else self.threshold)
        if self.of and isinstance(self.threshold, float | int):
            predicate = f"{describe(self.metric, self.op, self.factor, self.of)} = {self.threshold:.6g}"
        if self.note or self.value is None:
            return f"{self.text} ({predicate}; {self.note})"
        return f"{self.text} (measured {self.metric} = {self.value:.6g}; required {predicate})"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form, as written in result.json (a relative criterion: also ``of`` and ``factor``)."""
        out = {"text": self.text, "passed": self.passed, "value": self.value, "metric": self.metric,
               "threshold": self.threshold, "op": self.op, "note": self.note}
        return {**out, "of": self.of, "factor": self.factor} if self.of else out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CriterionResult:
        """Read back a ``to_dict`` form (tolerates missing op/note/of)."""
        return cls(text=data["text"], passed=bool(data["passed"]), value=data.get("value"),
                   threshold=data.get("threshold"), metric=data.get("metric", ""),
                   op=data.get("op", ""), note=data.get("note", ""), of=data.get("of", ""),
                   factor=float(data.get("factor", math.nan)))


def evaluate_all(criteria: Sequence[Criterion], metrics: Mapping[str, Any]) -> list[CriterionResult]:
    """Evaluate each criterion in order."""
    return [criterion.evaluate(metrics) for criterion in criteria]
