"""Known failures of a suite: strict, as pytest's xfail(strict=True)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from scenarios.suite.command import mark_known
from scenarios.suite.junit import suite_junit
from scenarios.suite.report import counts, exit_code, final_line, run_record
from scenarios.suite.spec import parse_suite
from tests.scenarios.suite.test_reports import outcome

GOOD = {"lines_lost": 0, "compensated_mesh_error_mm": 1.0}
BAD = {"lines_lost": 0, "compensated_mesh_error_mm": 44.5}


def test_known_failures_are_read_and_checked(tmp_path):
    data = {"suite": {"name": "s"}, "runs": [{"scenario": "flat_standing"}],
            "known_failures": [{"run": "flat_standing", "reason": "a bug"}]}
    suite, problems = parse_suite(data, "s.toml", tmp_path)
    assert problems == [] and suite is not None and suite.known_failures == {"flat_standing": "a bug"}
    data["known_failures"] = [{"run": "a", "reason": " "}, {"run": "b", "reason": "x"},
                              {"run": "b", "reason": "y"}, {"reason": "z"}]
    _, problems = parse_suite(data, "s.toml", tmp_path)
    keys = sorted(key for key, _ in problems)
    assert keys == ["known_failures[0].reason", "known_failures[2].run", "known_failures[3].run"]


def test_a_known_failure_that_fails_passes_the_suite_and_one_that_passes_fails_it(tmp_path):
    known = {"bad": "mesh error after a reconnect", "fixed": "was broken"}
    bad, fixed, good = (outcome(tmp_path, "bad", "fail", BAD), outcome(tmp_path, "fixed", "pass", GOOD),
                        outcome(tmp_path, "good", "pass", GOOD))
    for one in (bad, fixed, good):
        mark_known(one, known)
    assert (bad.verdict, fixed.verdict, good.verdict) == ("xfail", "xpass", "pass")
    assert exit_code([bad, good]) == 0 and exit_code([bad, fixed, good]) == 1
    assert run_record(bad)["known_failure"] == "mesh error after a reconnect"
    assert counts([bad, fixed, good]) == {"pass": 1, "fail": 0, "error": 0, "xfail": 1, "xpass": 1,
                                        "notrun": 0}
    assert "1 known failures, 1 known failures passed" in final_line([bad, fixed, good], 3.0, tmp_path)
    root = ET.fromstring(suite_junit([bad, fixed], "s", 3.0))
    skipped = root.find("testsuite[@name='bad']/testcase/skipped")
    assert skipped is not None and skipped.get("message").startswith("known failure (mesh error")
    assert root.find("testsuite[@name='bad']/testcase/failure") is None
    failure = root.find("testsuite[@name='fixed']/testcase[@name='fixed.known_failure']/failure")
    assert failure is not None and "remove it from known_failures" in failure.get("message")


def test_an_error_stays_an_error(tmp_path):
    crash = outcome(tmp_path, "crash", "error", {}, error="OSError")
    mark_known(crash, {"crash": "flaky"})
    assert crash.verdict == "error" and exit_code([crash]) == 3
