"""Results: result.json is always valid JSON (numpy types, NaN -> null); JUnit XML parses back."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from scenarios.format.criteria import Criterion, evaluate_all
from scenarios.judging.results import RunResult, dumps, junit_xml, read_result, to_jsonable, write_junit


def strict_load(text: str):
    """json.loads that refuses NaN/Infinity tokens."""
    def refuse(token):
        raise ValueError(f"invalid JSON constant {token}")
    return json.loads(text, parse_constant=refuse)


def make_result(metrics, error=None) -> RunResult:
    criteria = [Criterion("wall_s", "<=", 25, "error small"), Criterion("lines_lost", "==", 0, "no loss")]
    return RunResult.judge("demo", 7, "direct", evaluate_all(criteria, metrics), metrics=metrics,
                           outputs={"report": Path("out/report.html")}, duration_wall_s=1.5,
                           error=error, seeds={"terrain": 3})


def test_numpy_types_and_nan_become_plain_json():
    value = {"a": np.float64("nan"), "b": np.int32(4), "c": np.arange(3), "d": (1.0, float("inf")),
             "e": np.bool_(True), "f": Path("x/y"), 3: np.float32(0.5)}
    data = strict_load(dumps(value))
    assert data == {"a": None, "b": 4, "c": [0, 1, 2], "d": [1.0, None], "e": True, "f": "x/y", "3": 0.5}
    assert to_jsonable(np.array([np.nan, 1.0])) == [None, 1.0]


def test_result_json_round_trip(tmp_path):
    result = make_result({"wall_s": np.float32(20.0), "lines_lost": np.int64(0), "curve": np.ones(2)})
    assert result.passed
    path = result.write_json(tmp_path / "run")
    assert path == tmp_path / "run" / "result.json"
    data = strict_load(path.read_text())
    assert list(data)[:8] == ["scenario", "passed", "seed", "mode", "criteria", "metrics", "outputs",
                              "duration_wall_s"]
    assert data["criteria"][0] == {"text": "error small", "passed": True, "value": 20.0, "metric": "wall_s",
                                   "threshold": 25.0, "op": "<=", "note": ""}
    assert data["outputs"] == {"report": "out/report.html"}
    back = read_result(tmp_path / "run")
    assert back.passed and back.seed == 7 and back.criteria == result.criteria


def test_nan_metric_fails_and_is_written_as_null(tmp_path):
    result = make_result({"wall_s": float("nan"), "lines_lost": 0})
    assert not result.passed and [c.passed for c in result.criteria] == [False, True]
    data = strict_load(result.write_json(tmp_path).read_text())
    assert data["passed"] is False and data["metrics"]["wall_s"] is None
    assert data["criteria"][0]["value"] is None


def test_error_makes_the_run_fail_even_if_criteria_pass():
    result = make_result({"wall_s": 1.0, "lines_lost": 0}, error="RuntimeError: boom")
    assert all(c.passed for c in result.criteria) and not result.passed


def test_junit_one_suite_per_scenario_one_case_per_criterion(tmp_path):
    failing = make_result({"wall_s": 31.5, "lines_lost": 0})
    broken = RunResult.judge("other", 1, "hil", [], metrics={}, outputs={}, duration_wall_s=0.0,
                             error="RuntimeError: bad \x00 byte")
    path = write_junit([failing, broken], tmp_path / "junit" / "j.xml")
    root = ET.parse(path).getroot()
    assert root.tag == "testsuites"
    suites = root.findall("testsuite")
    assert [s.get("name") for s in suites] == ["demo", "other"]
    assert (suites[0].get("tests"), suites[0].get("failures"), suites[0].get("errors")) == ("2", "1", "0")
    cases = suites[0].findall("testcase")
    assert [c.get("name") for c in cases] == ["error small", "no loss"]
    failure = cases[0].find("failure")
    assert failure is not None and "error small" in failure.get("message")
    assert "31.5" in failure.get("message")
    assert cases[1].find("failure") is None
    assert suites[1].find("testcase/error").get("message") == "RuntimeError: bad ? byte"
    assert ET.fromstring(junit_xml([failing])).find("testsuite").get("name") == "demo"
