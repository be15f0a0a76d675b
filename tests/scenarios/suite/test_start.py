"""How a suite starts its runs (scenarios.suite.start): forked from the suite with the modules imported, or
fresh interpreters. The fork must give the same result as the fresh interpreter, keep each run its own
process (a run killed ends alone, as its error row), and free a direct run's job once its result is final
(the next run starts while the report is drawn)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from scenarios.cli.result_file import result_signal, say_result_final
from scenarios.suite.start import RESULT_FD_ENV, START_ENV, start_method
from tests.processes import script, stop

SHORT_SET = '{ "scenario.duration_s" = 3.0, "tilt.start_deg" = 40.0 }'
"""flat_standing in a few seconds: a 3 s moving part, one 40 -> 20 deg sweep."""
TIMING = {"wall_s", "real_time_factor"}
"""Metrics that are wall-clock times, not results."""
STARTED_S = 120.0
"""Generous wall time for a run to get going on a loaded machine."""


def suite_file(path: Path, names: list[str]) -> Path:
    runs = "".join(f'\n[[runs]]\nscenario = "flat_standing"\nname = "{n}"\nset = {SHORT_SET}\n'
                   for n in names)
    path.write_text(f'[suite]\nname = "mini"\n{runs}')
    return path


def rover_bench(*args: str, start: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, CI="true", **{START_ENV: start})
    return subprocess.run([script("rover-bench"), *args], capture_output=True, text=True, timeout=600,
                          env=env, check=False)


def read(path: Path) -> dict:
    return json.loads(path.read_text())


def test_the_start_method_is_exec_when_asked_or_when_another_thread_is_alive(monkeypatch):
    monkeypatch.setenv(START_ENV, "exec")
    assert start_method() == "exec"
    monkeypatch.delenv(START_ENV)
    release = threading.Event()
    thread = threading.Thread(target=release.wait, daemon=True)
    thread.start()
    try:
        assert start_method() == "exec"  # forking a process with two threads could hang its child
    finally:
        release.set()
        thread.join()


def test_a_run_says_its_result_is_final_once_on_the_descriptor_it_was_given(monkeypatch):
    read_fd, write_fd = os.pipe()
    try:
        monkeypatch.setenv(RESULT_FD_ENV, str(write_fd))
        fd = result_signal()
        assert fd == write_fd and RESULT_FD_ENV not in os.environ  # the onboard it starts does not see it
        say_result_final(fd)
        say_result_final(None)  # outside a suite: nothing
        assert os.read(read_fd, 8) == b"1" and os.read(read_fd, 8) == b""  # said, then closed
    finally:
        os.close(read_fd)
    monkeypatch.setenv(RESULT_FD_ENV, "not a number")
    assert result_signal() is None


@pytest.mark.slow
def test_a_forked_run_gives_the_fresh_interpreters_result_and_frees_its_job_at_its_result(tmp_path):
    forked = tmp_path / "fork"
    done = rover_bench("run", "--suite", str(suite_file(tmp_path / "two.toml", ["a", "b"])), "--jobs", "1",
                       "--out", str(forked), start="fork")
    assert done.returncode == 0, done.stdout + done.stderr
    fresh = tmp_path / "exec"
    again = rover_bench("run", "--suite", str(suite_file(tmp_path / "one.toml", ["a"])), "--out", str(fresh),
                        start="exec")
    assert again.returncode == 0, again.stdout + again.stderr
    a, b = read(forked / "suite.json")["runs"]
    starts = (a["start"], b["start"], read(fresh / "suite.json")["runs"][0]["start"])
    assert starts == ("fork", "fork", "exec")
    first, second = sorted((a, b), key=lambda r: r["started_s"])
    assert first["result_s"] is not None and first["result_s"] < first["process_wall_s"]
    assert second["started_s"] >= first["started_s"] + first["result_s"]  # one job: after the first's result
    assert second["started_s"] < first["started_s"] + first["process_wall_s"]  # while it drew its report
    assert (forked / "a" / "report.html").is_file() and (forked / "b" / "report.html").is_file()
    metrics = [{k: v for k, v in read(folder / "a" / "result.json")["metrics"].items() if k not in TIMING}
               for folder in (forked, fresh)]
    assert metrics[0] == metrics[1]
    assert "PASS  flat_standing" in (forked / "a" / "run.log").read_text()  # the run's own output, in its log


@pytest.mark.slow
def test_a_forked_run_killed_outright_is_an_error_row_and_the_other_run_ends_alone(tmp_path):
    out = tmp_path / "suite"
    env = dict(os.environ, CI="true", **{START_ENV: "fork"})
    command = [script("rover-bench"), "run", "--suite", str(suite_file(tmp_path / "two.toml", ["a", "b"])),
               "--set", "scenario.duration_s=20", "--jobs", "2", "--out", str(out)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        kids = _wait_for_children(proc, 2)
        os.kill(kids[0], signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        stop(proc)
    assert proc.returncode == 3, stdout + stderr
    rows = {r["name"]: r for r in read(out / "suite.json")["runs"]}
    killed = [r for r in rows.values() if r["verdict"] == "error"]
    assert len(killed) == 1 and "killed by SIGKILL" in killed[0]["error"], rows
    assert [r["verdict"] for r in rows.values() if r is not killed[0]] == ["pass"]
    assert read(Path(killed[0]["result"]))["passed"] is False


def _wait_for_children(proc: subprocess.Popen, count: int) -> list[int]:
    """The suite's run processes once ``count`` of them are going (each has made its session)."""
    deadline = time.monotonic() + STARTED_S
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the suite ended before its runs started"
        kids = [int(p) for task in Path(f"/proc/{proc.pid}/task").iterdir()
                for p in (task / "children").read_text().split()]
        if len(kids) >= count and all(os.getpgid(k) == k for k in kids):
            return kids
        time.sleep(0.05)
    raise AssertionError("the runs did not start")
