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


def describe(metric: str, op: str, threshold: float | tuple[float, float]) -> str:
    """Readable form of a predicate, e.g. ``lines_lost == 0`` or ``pitch_max_deg within [9.5, 11]``."""
    if op == "within" and isinstance(threshold, tuple):
        return f"{metric} within [{threshold[0]:g}, {threshold[1]:g}]"
    return f"{metric} {op} {threshold:g}" if isinstance(threshold, float) else f"{metric} {op} {threshold}"


@dataclass(frozen=True)
class Criterion(Validated):
    """A predicate ``metric op value``; ``text`` is what the report says and the failure message."""

    metric: str = choice(REQUIRED, CRITERION_METRICS, doc="a metric a runner produces (format.metrics)")
    op: str = choice("<=", OP_NAMES, doc="comparison operator")
    value: float | tuple[float, float] = custom(0.0, _check_threshold, doc="threshold or [lo, hi]", schema={
        "oneOf": [{"type": "number"}, {"type": "array", "items": {"type": "number"}, "minItems": 2,
                                       "maxItems": 2}]})
    text: str = text("", doc="readable statement of what must hold (default: the predicate)")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """Cross-field rules: ``within`` needs [lo, hi] with lo <= hi; other ops need one number."""
        op, value = values.get("op", "<="), values.get("value", 0.0)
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
            object.__setattr__(self, "text", describe(self.metric, self.op, self.value))

    @property
    def predicate(self) -> str:
        """The predicate in readable form (``metric op value``)."""
        return describe(self.metric, self.op, self.value)

    def holds(self, measured: float) -> bool:
        """True when the measured value satisfies the predicate (NaN never does)."""
        if math.isnan(measured):
            return False
        if self.op == "within":
            lo, hi = self.value  # type: ignore[misc]
            return lo <= measured <= hi
        return bool(OPS[self.op](measured, self.value))

    def evaluate(self, metrics: Mapping[str, Any]) -> CriterionResult:
        """Judge this criterion against a metrics dict; a missing, non-numeric or NaN metric fails.

        A metric the run names in ``metrics_unavailable`` (metric -> reason) fails as "not available",
        with that reason.
        """
        unavailable = metrics.get("metrics_unavailable")
        if self.metric not in metrics and isinstance(unavailable, Mapping) and self.metric in unavailable:
            why = unavailable[self.metric]
            return self._result(False, None, f"metric {self.metric!r} not available: {why}")
        if self.metric not in metrics:
            known = ", ".join(sorted(metrics)) or "none"
            return self._result(False, None, f"metric {self.metric!r} missing from the run's metrics "
                                             f"(the run produced: {known})")
        raw = metrics[self.metric]
        raw = int(raw) if isinstance(raw, bool | np.bool_) else raw
        if not is_number(raw):
            return self._result(False, None, f"metric {self.metric!r} is not a number: {show(raw)}")
        measured = float(raw)
        if math.isnan(measured):
            what = METRICS[self.metric].doc if self.metric in METRICS else "?"
            return self._result(False, measured, f"metric {self.metric!r} is NaN: the run had nothing to "
                                                 f"measure it on ({what})")
        return self._result(self.holds(measured), measured, "")

    def _result(self, passed: bool, measured: float | None, note: str) -> CriterionResult:
        threshold = list(self.value) if isinstance(self.value, tuple) else self.value
        return CriterionResult(text=self.text, passed=passed, value=measured, threshold=threshold,
                               metric=self.metric, op=self.op, note=note)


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

    @property
    def message(self) -> str:
        """The failure (or success) message: the criterion text with the measured value."""
        predicate = describe(self.metric, self.op, tuple(self.threshold)
                             if isinstance(self.threshold, list) else self.threshold)
        if self.note or self.value is None:
            return f"{self.text} ({predicate}; {self.note})"
        return f"{self.text} (measured {self.metric} = {self.value:.6g}; required {predicate})"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form, as written in result.json."""
        return {"text": self.text, "passed": self.passed, "value": self.value, "metric": self.metric,
                "threshold": self.threshold, "op": self.op, "note": self.note}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CriterionResult:
        """Read back a ``to_dict`` form (tolerates missing op/note)."""
        return cls(text=data["text"], passed=bool(data["passed"]), value=data.get("value"),
                   threshold=data.get("threshold"), metric=data.get("metric", ""),
                   op=data.get("op", ""), note=data.get("note", ""))


def evaluate_all(criteria: Sequence[Criterion], metrics: Mapping[str, Any]) -> list[CriterionResult]:
    """Evaluate each criterion in order."""
    return [criterion.evaluate(metrics) for criterion in criteria]
