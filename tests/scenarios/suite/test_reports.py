"""suite.json rows, the JUnit file, the summary table, the exit code and the progress output."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET

from scenarios.format.criteria import Criterion, evaluate_all
from scenarios.format.loader import load_scenario
from scenarios.judging.results import RunResult
from scenarios.suite.execute import Outcome
from scenarios.suite.junit import suite_junit
from scenarios.suite.plan import PlannedRun
from scenarios.suite.report import Progress, exit_code, run_record, summary_table

CRITERIA = (Criterion(metric="lines_lost", op="==", value=0.0),
            Criterion(metric="compensated_mesh_error_mm", op="<=", value=5.0))


def outcome(tmp_path, name: str, verdict: str, metrics: dict, error: str | None = None) -> Outcome:
    scenario = load_scenario("flat_standing")
    run = PlannedRun(name, "flat_standing", None, None, (), scenario)
    folder = tmp_path / name
    folder.mkdir()
    (folder / "result.json").write_text("{}")
    result = RunResult.judge(scenario.name, 0, "direct", evaluate_all(CRITERIA, metrics), metrics=metrics,
                             outputs={}, duration_wall_s=2.5, error=error)
    return Outcome(run, folder, ["python", "-m", "scenarios.cli.main", "run"], verdict=verdict, exit_code=0,
                   result=result, error=error, traceback="Traceback (most recent call last):\n  boom" if error
                   else "")


def test_junit_has_a_testcase_per_criterion_and_an_error_per_crash(tmp_path):
    outcomes = [outcome(tmp_path, "good", "pass", {"lines_lost": 0, "compensated_mesh_error_mm": 1.0}),
                outcome(tmp_path, "bad", "fail", {"lines_lost": 0, "compensated_mesh_error_mm": 44.5}),
                outcome(tmp_path, "crash", "error", {}, error="OSError: disk full")]
    root = ET.fromstring(suite_junit(outcomes, "mini", 9.0))
    assert (root.get("tests"), root.get("failures"), root.get("errors")) == ("7", "1", "1")
    names = [c.get("name") for c in root.iter("testcase")]
    assert names[:4] == ["good.lines_lost", "good.compensated_mesh_error_mm", "bad.lines_lost",
                         "bad.compensated_mesh_error_mm"]
    failure = root.find("testsuite[@name='bad']/testcase/failure")
    assert failure is not None and failure.get("message") == "measured 44.5, limit <= 5"
    error = root.find("testsuite[@name='crash']/testcase[@name='crash.run']/error")
    assert error is not None and "disk full" in error.get("message") and "Traceback" in error.text
    assert len(root.findall("testsuite[@name='crash']/testcase/skipped")) == 2
    out = root.find("testsuite[@name='good']/testcase/system-out").text
    assert f"[[ATTACHMENT|{tmp_path / 'good' / 'result.json'}]]" in out


def test_rows_table_and_exit_codes(tmp_path):
    good = outcome(tmp_path, "good", "pass", {"lines_lost": 0, "compensated_mesh_error_mm": 1.0})
    bad = outcome(tmp_path, "bad", "fail", {"lines_lost": 0, "compensated_mesh_error_mm": 44.5})
    crash = outcome(tmp_path, "crash", "error", {}, error="OSError: disk full")
    row = run_record(bad)
    assert row["verdict"] == "fail" and row["wall_s"] == 2.5 and row["folder"] == str(tmp_path / "bad")
    assert row["failed"] == [{"metric": "compensated_mesh_error_mm", "text": "compensated_mesh_error_mm <= 5",
                              "measured": 44.5, "op": "<=", "limit": 5.0, "note": "",
                              "message": "measured 44.5, limit <= 5"}]
    assert exit_code([good]) == 0 and exit_code([good, bad]) == 1 and exit_code([bad, crash, good]) == 3
    table = summary_table([good, bad, crash])
    assert "bad    FAIL     compensated_mesh_error_mm measured 44.5, limit <= 5" in table
    assert "crash  ERROR    OSError: disk full" in table


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_in_ci_and_a_bar_on_a_terminal(tmp_path, monkeypatch):
    done = outcome(tmp_path, "good", "pass", {"lines_lost": 0, "compensated_mesh_error_mm": 1.0})
    monkeypatch.setenv("CI", "true")
    stream = Tty()
    progress = Progress(2, stream)
    progress.finished(done)
    progress.close()
    assert progress.bar is None and stream.getvalue() == "[1/2] PASS  good  2.5 s\n"
    monkeypatch.delenv("CI")
    progress = Progress(2, Tty())
    assert progress.bar is not None
    progress.finished(done)
    progress.close()
    assert "[1/2] PASS  good" in progress.stream.getvalue()
    assert Progress(2, io.StringIO()).bar is None  # not a terminal: plain lines
