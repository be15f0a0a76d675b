"""A HIL run whose onboard program is stopped by a signal is a run error, never a pass: the user's
``rover-bench run`` exits 3 and result.json says why; the onboard's own summary says where it stopped."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from scenarios.cli.main import EXIT_ERROR
from tests.processes import child, script

pytestmark = pytest.mark.paced


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(p) for p in f.read().split()]
    except OSError:
        return []


def _wait_for(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.slow
def test_onboard_stopped_by_sigterm_is_a_run_error(tmp_path):
    out = tmp_path / "run"
    command = [script("rover-bench"), "run", "flat_standing", "--mode", "hil", "--speed", "2",
               "--out", str(out)]
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    with child(command, how=signal.SIGKILL, **pipes) as bench:
        onboard = _wait_for(lambda: _children(bench.pid), 60.0, "the onboard process")[0]
        _wait_for(lambda: _has_open(onboard, out / "can.pty"), 60.0, "the onboard to open its CAN bus")
        time.sleep(2.0)  # well into its plan (the reference sweep lasts 10 s of simulated time)
        os.kill(onboard, signal.SIGTERM)
        stdout, stderr = bench.communicate(timeout=120)
    assert bench.returncode == EXIT_ERROR, stdout + stderr
    result = json.loads((out / "result.json").read_text(encoding="utf-8"))
    assert result["passed"] is False
    assert "stopped by signal" in result["error"], result["error"]
    summary = json.loads((out / "onboard" / "summary.json").read_text(encoding="utf-8"))
    assert summary["stopped_by"] == "signal" and summary["plan_done"] is False
    assert summary["stopped_in"]["phase"] in ("to_start", "reference", "return", "moving")
    assert summary["stopped_in"]["t_s"] > 0


def _has_open(pid: int, link: Path) -> bool:
    """True when process pid has the pty behind ``link`` open."""
    try:
        target = os.path.realpath(link)
        return any(os.path.realpath(f"/proc/{pid}/fd/{fd}") == target for fd in os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return False
