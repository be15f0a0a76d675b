"""Criteria: predicates on metrics; a missing, non-numeric or NaN metric fails, never passes silently."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimator.errors import ConfigError
from scenarios.format.criteria import Criterion, CriterionResult, evaluate_all


@pytest.mark.parametrize(("op", "value", "measured", "passed"), [
    ("<", 25, 24.9, True), ("<", 25, 25.0, False),
    ("<=", 25, 25.0, True), ("<=", 25, 25.01, False),
    (">", 150, 150.0, False), (">", 150, 150.5, True),
    (">=", 150, 150.0, True), (">=", 150, 149.9, False),
    ("==", 0, 0, True), ("==", 0, 1, False), ("==", 0.3, 0.1 + 0.2, True),
    ("within", (9.5, 11.0), 9.5, True), ("within", (9.5, 11.0), 11.0, True),
    ("within", (9.5, 11.0), 11.01, False), ("within", (9.5, 11.0), 9.49, False),
])
def test_operators(op, value, measured, passed):
    result = Criterion("m", op, value, "m holds").evaluate({"m": measured})
    assert result.passed is passed
    assert result.value == pytest.approx(measured)
    assert result.metric == "m" and result.text == "m holds"


def test_missing_metric_fails_with_clear_text():
    result = Criterion("lines_lost", "==", 0, "no line lost").evaluate({"other": 1.0})
    assert result.passed is False and result.value is None
    assert "'lines_lost' missing" in result.message and "other" in result.message
    assert result.message.startswith("no line lost")


@pytest.mark.parametrize("bad", [float("nan"), np.float32("nan"), "12", None, [1.0]])
def test_nan_and_non_numbers_fail_for_every_op(bad):
    for op, value in (("<", 1e9), (">", -1e9), ("within", (-1e9, 1e9)), ("==", 0)):
        result = Criterion("m", op, value).evaluate({"m": bad})
        assert result.passed is False, (op, bad)
        assert result.note


def test_numpy_and_bool_metrics_are_numbers():
    assert Criterion("n", "==", 3).evaluate({"n": np.int64(3)}).passed
    assert Criterion("e", "<=", 25).evaluate({"e": np.float32(20.5)}).value == pytest.approx(20.5)
    assert isinstance(Criterion("e", "<=", 25).evaluate({"e": np.float32(20.5)}).value, float)
    assert Criterion("ok", "==", 1).evaluate({"ok": True}).passed


def test_default_text_is_the_predicate_and_message_has_measured_value():
    criterion = Criterion("pitch_max_deg", "within", [10.3, 11.7])
    assert criterion.text == "pitch_max_deg within [10.3, 11.7]"
    assert criterion.value == (10.3, 11.7)
    result = criterion.evaluate({"pitch_max_deg": 12.25})
    assert not result.passed
    assert "12.25" in result.message and "[10.3, 11.7]" in result.message
    assert result.threshold == [10.3, 11.7]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"metric": "m", "op": "~="}, "allowed: '<', '<=', '>', '>=', '==', 'within'"),
    ({"metric": "", "op": "<"}, "metric"),
    ({"metric": "m", "op": "within", "value": 3}, "needs an array"),
    ({"metric": "m", "op": "within", "value": (2, 1)}, "lo <= hi"),
    ({"metric": "m", "op": "<", "value": (1, 2)}, "single number"),
    ({"metric": "m", "op": "<", "value": float("nan")}, "not finite"),
])
def test_bad_criteria_are_refused(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Criterion(**kwargs)


def test_evaluate_all_keeps_order_and_round_trips():
    criteria = [Criterion("a", "<", 1, "a small"), Criterion("b", ">", 1, "b big")]
    results = evaluate_all(criteria, {"a": 0.5, "b": 0.5})
    assert [r.passed for r in results] == [True, False]
    again = [CriterionResult.from_dict(r.to_dict()) for r in results]
    assert again == results
    assert math.isclose(results[1].threshold, 1.0)
