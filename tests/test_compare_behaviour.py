"""The behaviour comparison of two commits tells a changed metric, verdict or criterion."""

import importlib.util
from pathlib import Path

SPEC = importlib.util.spec_from_file_location(
    "compare_behaviour", Path(__file__).resolve().parents[1] / "tools" / "compare_behaviour.py")
compare = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(compare)


def _result(value: float, passed: bool = True) -> dict:
    return {"passed": passed, "metrics": {"slip_rmse": value, "lines": 200},
            "criteria": [{"text": "rmse", "metric": "slip_rmse", "passed": passed}]}


def test_metrics_equal_to_three_significant_digits_are_the_same():
    assert compare.differences(_result(0.031234), _result(0.031236), 3) == []


def test_a_metric_changed_in_the_third_digit_is_reported():
    found = compare.differences(_result(0.0312), _result(0.0313), 3)
    assert found == ["metric slip_rmse: 0.0312 -> 0.0313"]


def test_a_changed_verdict_and_criterion_are_reported():
    found = compare.differences(_result(0.03), _result(0.03, passed=False), 3)
    assert "passed: True -> False" in found
    assert "criterion slip_rmse: True -> False" in found


def test_a_metric_that_appears_or_goes_is_reported():
    before, after = _result(0.03), _result(0.03)
    del after["metrics"]["lines"]
    assert compare.differences(before, after, 3) == ["metric lines: 200 -> missing"]


def test_nan_equals_nan():
    assert compare.differences(_result(float("nan")), _result(float("nan")), 3) == []


def test_a_result_without_an_error_is_compared_and_wall_clock_metrics_are_not():
    before, after = _result(0.0312), _result(0.0313)  # as result.json has them: "error": null
    before.update(error=None, metrics={**before["metrics"], "wall_s": 10.0, "real_time_factor": 3.0})
    after.update(error=None, metrics={**after["metrics"], "wall_s": 12.0, "real_time_factor": 2.5})
    assert compare.differences(before, after, 3) == ["metric slip_rmse: 0.0312 -> 0.0313"]
    assert compare.differences({**before, "error": "boom"}, {**after, "error": "boom"}, 3) == []


def test_a_changed_metric_that_is_not_a_number_is_reported():
    before, after = _result(0.03), _result(0.03)
    before["metrics"]["phase"], after["metrics"]["phase"] = "return", "reference"
    assert compare.differences(before, after, 3) == ["metric phase: 'return' -> 'reference'"]


def test_two_criteria_on_one_metric_are_compared_apart():
    before, after = _result(0.03), _result(0.03)
    for r, second in ((before, True), (after, False)):
        r["criteria"].append({"text": "rmse, tighter", "metric": "slip_rmse", "passed": second})
    assert compare.differences(before, after, 3) == ["criterion slip_rmse #2: True -> False"]
