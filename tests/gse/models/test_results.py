"""Scenario results: the files rover-bench writes (result.json, JUnit XML), read by the GSE; comparison."""

import json

import pytest

from estimator.errors import ConfigError
from gse.models.results import compare, load_result
from scenarios.format.criteria import CriterionResult
from scenarios.judging.results import RunResult, write_junit


def run_result(rmse=0.025, delay=0.79):
    criteria = [
        CriterionResult("slip RMSE after 3 s", rmse <= 0.05, rmse, 0.05, "slip_rmse", "<="),
        CriterionResult("warning within 1 s", delay <= 1.0, delay, 1.0, "warning_delay_s", "<="),
        CriterionResult("no false alarm", True, 0.0, 0.0, "false_alarms", "=="),
    ]
    return RunResult.judge("slip_ramp", 3, "hil", criteria, metrics={"slip_rmse": rmse}, outputs={},
                           duration_wall_s=12.0)


def test_result_json_and_junit_give_the_same_criteria(tmp_path):
    result = run_result(delay=1.4)
    folder = tmp_path / "run"
    result.write_json(folder)
    junit = write_junit(result, tmp_path / "junit.xml")
    from_json, from_xml = load_result(folder), load_result(junit)
    for r in (from_json, from_xml):
        assert (r.scenario, r.passed, r.seed, r.verdict) == ("slip_ramp", False, 3, "FAIL")
        assert [c.text for c in r.criteria] == ["slip RMSE after 3 s", "warning within 1 s", "no false alarm"]
        assert [c.passed for c in r.criteria] == [True, False, True]
    assert from_json.criteria[1].value == pytest.approx(1.4)
    assert from_xml.criteria[1].value == pytest.approx(1.4)   # read back from the failure message
    assert from_xml.criteria[0].value is None                  # JUnit keeps no value for a pass


def test_compare_aligns_by_text_and_reports_the_change(tmp_path):
    a = load_result(run_result(delay=0.8).write_json(tmp_path / "a"))
    data = run_result(delay=1.3).to_dict()
    data["criteria"].append({"text": "new criterion", "passed": True, "value": 1})
    (tmp_path / "b.json").write_text(json.dumps(data))
    rows = compare(a, load_result(tmp_path / "b.json"))
    assert [r.text for r in rows][-1] == "new criterion" and rows[-1].a is None and rows[-1].changed
    assert rows[1].changed and rows[1].delta == pytest.approx(0.5)
    assert not rows[0].changed and rows[0].delta == pytest.approx(0.0)


@pytest.mark.parametrize("content, message", [
    ("{not json", "not JSON nor JUnit XML"),
    ('{"scenario": "x"}', "needs the keys"),
    ('{"scenario": "x", "criteria": [{"text": "t"}]}', "criterion 0 needs"),
    ("<testsuites><testsuite", "malformed JUnit XML"),
    ("<testsuites/>", "without a <testsuite>"),
])
def test_bad_result_files_are_refused_by_name(tmp_path, content, message):
    path = tmp_path / "r.json"
    path.write_text(content)
    with pytest.raises(ConfigError, match=message):
        load_result(path)
    with pytest.raises(ConfigError, match="cannot be read"):
        load_result(tmp_path / "missing.json")
