"""Criteria: predicates on metrics; a missing, non-numeric or NaN metric fails, never passes silently."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimator.errors import ConfigError
from scenarios.format.criteria import Criterion, CriterionResult, evaluate_all

M = "compensated_mesh_error_mm"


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
    result = Criterion(M, op, value, "M holds").evaluate({M: measured})
    assert result.passed is passed
    assert result.value == pytest.approx(measured)
    assert result.metric == M and result.text == "M holds"


def test_missing_metric_fails_with_clear_text():
    result = Criterion("lines_lost", "==", 0, "no line lost").evaluate({"other": 1.0})
    assert result.passed is False and result.value is None
    assert "'lines_lost' missing" in result.message and "other" in result.message
    assert result.message.startswith("no line lost")


@pytest.mark.parametrize("bad", [float("nan"), np.float32("nan"), "12", None, [1.0]])
def test_nan_and_non_numbers_fail_for_every_op(bad):
    for op, value in (("<", 1e9), (">", -1e9), ("within", (-1e9, 1e9)), ("==", 0)):
        result = Criterion(M, op, value).evaluate({M: bad})
        assert result.passed is False, (op, bad)
        assert result.note


def test_numpy_and_bool_metrics_are_numbers():
    assert Criterion("lines_lost", "==", 3).evaluate({"lines_lost": np.int64(3)}).passed
    assert Criterion(M, "<=", 25).evaluate({M: np.float32(20.5)}).value == pytest.approx(20.5)
    assert isinstance(Criterion(M, "<=", 25).evaluate({M: np.float32(20.5)}).value, float)
    assert Criterion("false_alarms", "==", 1).evaluate({"false_alarms": True}).passed


def test_default_text_is_the_predicate_and_message_has_measured_value():
    criterion = Criterion("pitch_max_deg", "within", [10.3, 11.7])
    assert criterion.text == "pitch_max_deg within [10.3, 11.7]"
    assert criterion.value == (10.3, 11.7)
    result = criterion.evaluate({"pitch_max_deg": 12.25})
    assert not result.passed
    assert "12.25" in result.message and "[10.3, 11.7]" in result.message
    assert result.threshold == [10.3, 11.7]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"metric": M, "op": "~="}, "allowed: '<', '<=', '>', '>=', '==', 'within'"),
    ({"metric": "", "op": "<"}, "metric"),
    ({"metric": "mesh_eror_mm", "op": "<"}, r"metric: 'mesh_eror_mm' is not a valid choice; allowed"),
    ({"metric": "onboard_stopped_by", "op": "<"}, "not a valid choice"),
    ({"metric": M, "op": "within", "value": 3}, "needs an array"),
    ({"metric": M, "op": "within", "value": (2, 1)}, "lo <= hi"),
    ({"metric": M, "op": "<", "value": (1, 2)}, "single number"),
    ({"metric": M, "op": "<", "value": float("nan")}, "not finite"),
])
def test_bad_criteria_are_refused(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Criterion(**kwargs)


def test_evaluate_all_keeps_order_and_round_trips():
    criteria = [Criterion("slip_rmse", "<", 1, "a small"), Criterion("lines_lost", ">", 1, "b big")]
    results = evaluate_all(criteria, {"slip_rmse": 0.5, "lines_lost": 0.5})
    assert [r.passed for r in results] == [True, False]
    again = [CriterionResult.from_dict(r.to_dict()) for r in results]
    assert again == results
    assert math.isclose(results[1].threshold, 1.0)


def test_a_bound_relative_to_another_metric():
    """``warning_delay_m <= 1.3 x oracle_warning_delay_m``: the bound is the factor times the run's other
    metric; either metric missing or NaN fails, and ``within`` takes no factor."""
    c = Criterion("warning_delay_m", "<=", 1.3, of="oracle_warning_delay_m")
    assert c.text == "warning_delay_m <= 1.3 x oracle_warning_delay_m"
    ok = c.evaluate({"warning_delay_m": 0.05, "oracle_warning_delay_m": 0.04})
    assert ok.passed and ok.threshold == pytest.approx(0.052) and ok.value == pytest.approx(0.05)
    assert "1.3 x oracle_warning_delay_m = 0.052" in ok.message
    assert not c.evaluate({"warning_delay_m": 0.06, "oracle_warning_delay_m": 0.04}).passed
    assert c.evaluate({"warning_delay_m": 0.0, "oracle_warning_delay_m": 0.0}).passed  # no rise: vacuous
    assert c.evaluate({"warning_delay_m": math.inf, "oracle_warning_delay_m": math.inf}).passed
    missing = c.evaluate({"warning_delay_m": 0.05})
    assert not missing.passed and "'oracle_warning_delay_m' missing" in missing.message
    assert not c.evaluate({"warning_delay_m": 0.05, "oracle_warning_delay_m": math.nan}).passed
    back = CriterionResult.from_dict(ok.to_dict())
    assert back == ok and back.of == "oracle_warning_delay_m" and back.factor == pytest.approx(1.3)
    with pytest.raises(ConfigError, match="within"):
        Criterion("warning_delay_m", "within", [0, 1], of="oracle_warning_delay_m")
    with pytest.raises(ConfigError, match="not a valid choice"):
        Criterion("warning_delay_m", "<=", 1.3, of="oracle_warning_delay")
