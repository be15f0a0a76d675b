"""The onboard's exit in a HIL run: an error unless the scenario judges it (a criterion on onboard_exit_code);
a timeout stays an error whatever the criteria; the exit, the stop and the failure are metrics."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from scenarios.format.loader import loads_scenario
from scenarios.runners.hil import OnboardRunError, _check_onboard_ended, exit_judged

HEAD = '[scenario]\nname = "x"\nduration_s = 5\nmode = "hil"\n'
EXIT_3 = '[[criteria]]\nmetric = "onboard_exit_code"\nop = "=="\nvalue = 3\n'


class FakeProcess:
    """What _check_onboard_ended reads of an OnboardProcess."""

    def __init__(self, signalled: str | None = None) -> None:
        self.signalled = signalled

    def log_text(self) -> str:
        return "rover-onboard: error: lrf rebooted"


def summary(folder: Path, **values: object) -> Path:
    """An onboard folder with a summary.json of these values."""
    (folder / "summary.json").write_text(json.dumps(values), encoding="utf-8")
    return folder


def test_a_criterion_on_the_exit_code_makes_the_exit_judged():
    assert exit_judged(loads_scenario(HEAD + EXIT_3))
    assert not exit_judged(loads_scenario(HEAD + '[[criteria]]\nmetric = "lines_lost"\nvalue = 0\n'))


def test_exit_3_is_an_error_unless_judged(tmp_path: Path):
    folder = summary(tmp_path, stopped_by="device", plan_done=False, device_failure="lrf rebooted first")
    with pytest.raises(OnboardRunError, match="exited with 3"):
        _check_onboard_ended(FakeProcess(), 3, "done", 30.0, folder)
    end = _check_onboard_ended(FakeProcess(), 3, "done", 30.0, folder, judged=True)
    assert end.problem.startswith("rover-onboard exited with 3")
    assert end.metrics() == {"onboard_exit_code": 3, "onboard_stopped_by": "device",
                             "onboard_failure": "lrf rebooted first"}


def test_a_complete_run_has_no_problem_and_its_exit_as_metrics(tmp_path: Path):
    folder = summary(tmp_path, stopped_by="plan", plan_done=True, device_failure=None)
    end = _check_onboard_ended(FakeProcess(), 0, "done", 30.0, folder)
    assert end.problem == "" and end.metrics()["onboard_exit_code"] == 0
    assert end.metrics()["onboard_failure"] == ""


def test_exit_0_without_a_complete_plan_is_still_refused_unless_judged(tmp_path: Path):
    folder = summary(tmp_path, stopped_by="signal", plan_done=False, stopped_in={"phase": "moving", "t_s": 9})
    with pytest.raises(OnboardRunError, match="did not complete its plan: stopped by signal"):
        _check_onboard_ended(FakeProcess(), 0, "done", 30.0, folder)
    end = _check_onboard_ended(FakeProcess(), 0, "done", 30.0, folder, judged=True)
    assert "stopped by signal" in end.problem


def test_a_timeout_is_an_error_even_when_the_exit_is_judged(tmp_path: Path):
    with pytest.raises(OnboardRunError, match="timeout"):
        _check_onboard_ended(FakeProcess("SIGTERM"), -15, "sim_limit", 99.0, tmp_path, judged=True)


def test_a_missing_summary_is_judged_as_a_problem_with_no_stop(tmp_path: Path):
    end = _check_onboard_ended(FakeProcess(), 3, "done", 30.0, tmp_path, judged=True)
    assert end.stopped_by == "" and end.code == 3 and end.problem
    assert math.isnan(_check_onboard_ended(FakeProcess(), None, "done", 1.0, tmp_path,
                                           judged=True).metrics()["onboard_exit_code"])
