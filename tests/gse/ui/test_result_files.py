"""Opening a result file on the Scenarios tab of the real window: a file that is not a rover-bench result
(binary, criteria not a list, a pass/fail that is not true or false) is refused in the log, naming the file
and what is allowed; it is never shown as a verdict (a "passed": "no" was shown as PASS)."""

import json

import pytest


@pytest.fixture
def panel(open_window):
    return open_window(clock=lambda: 0.0).scenarios


def result(**changes):
    base = {"scenario": "slip_ramp", "passed": False, "seed": 3, "mode": "hil",
            "criteria": [{"text": "slip RMSE <= 0.05", "passed": False, "value": 0.051, "threshold": 0.05}]}
    return json.dumps({**base, **changes})


CRITERION = {"text": "slip RMSE <= 0.05", "value": 0.051}
BAD = {
    "binary": (b"\x89PNG\r\n\x1a\n\x00\xff", "not UTF-8 text"),
    "criteria_number": (result(criteria=5), "criteria = 5: allowed a list of criteria"),
    "passed_text": (result(criteria=[{**CRITERION, "passed": "no"}]),
                    "criterion 0 'passed' = 'no': allowed true or false"),
    "verdict_text": (result(passed="maybe"), "'passed' = 'maybe': allowed true or false"),
    "value_text": (result(criteria=[{**CRITERION, "passed": True, "value": "abc"}]),
                   "criterion 0 'value' = 'abc': allowed a number or null"),
    "seed_text": (result(seed="three"), "'seed' = 'three': allowed an integer or null"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_file_that_is_no_result_is_refused_in_the_log(panel, case, tmp_path):
    content, expected = BAD[case]
    path = tmp_path / "result.json"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    panel.show_result(panel.open_result(path))
    assert panel.verdict.text() == "cannot open result (see log)"
    assert f"cannot open result: result file {path}: {expected}" in panel.log.toPlainText()
    assert panel.criteria.rowCount() == 0


def test_a_good_result_is_shown_with_its_verdict(panel, tmp_path):
    path = tmp_path / "result.json"
    path.write_text(result())
    panel.show_result(panel.open_result(path))
    assert panel.verdict.text().startswith("slip_ramp: FAIL  (seed 3, mode hil)")
    assert panel.criteria.item(0, 2).text() == "FAIL"
