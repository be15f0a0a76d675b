"""Clean ends of ``rover-bench run``, driven from outside as a user's shell or CI runner does: SIGTERM and
SIGINT to a HIL run, a direct run and a suite, and a disk that fills (a small tmpfs, mounted here when
the machine lets the tests mount one, else skipped with the reason).

After a signal: result.json says ``signal: SIGTERM`` (verdict error), the recording replays to its footer
with the project's reader and with mcap's, the onboard and every other child is gone, no temporary file
is left (the truth's chunks, a provisional result), and the exit is 128 + the signal's number. On a full
disk: exit 3 naming the path and the space left, no traceback, result.json written, the recording
readable up to its last complete chunk."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from mcap.reader import make_reader

from estimator.protocols.recording import read_recording
from tests.disks import small_disk
from tests.processes import script, stop

SHORT = ["--set", "scenario.duration_s=3", "--set", "tilt.start_deg=40"]
"""flat_standing in a few seconds: a 3 s moving part, one 40 -> 20 deg sweep."""
LONG_DIRECT = ["--set", "scenario.duration_s=120"]
"""A direct run long enough to be stopped while it steps (minutes of wall time on any machine)."""
STARTED_S = 120.0
"""Generous wall time for a run to get going on a loaded machine."""
ENDED_S = 120.0


def _children(pid: int) -> list[int]:
    """The child processes of every thread of a process."""
    out: list[int] = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for task in tasks:
        try:
            out += [int(p) for p in Path(f"/proc/{pid}/task/{task}/children").read_text().split()]
        except OSError:
            continue
    return out


def _wait_for(predicate, timeout_s: float, what: str, proc: subprocess.Popen):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        assert proc.poll() is None, f"the command ended ({proc.returncode}) before {what}"
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _command_port(folder: Path) -> str:
    """The onboard's command endpoint once it has written its endpoints file (its plan is about to run)."""
    try:
        return json.loads((folder / "endpoints.json").read_text(encoding="utf-8")).get("command") or ""
    except (OSError, ValueError):
        return ""


def _alive(pids: list[int]) -> list[int]:
    alive = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.append(pid)
    return alive


def _start(args: list[str]) -> subprocess.Popen:
    env = dict(os.environ, CI="true")
    return subprocess.Popen([script("rover-bench"), "run", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)


def _recording_replays(path: Path) -> int:
    """The recording read to its footer by the project's reader and by mcap's; its message count."""
    recording = read_recording(path)
    assert recording.complete and not recording.damaged, recording.damage
    assert recording.messages, "an empty recording"
    with open(path, "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == len(recording.messages)
    return len(recording.messages)


def _leftovers(out: Path) -> list[str]:
    """Temporary files in a run folder: the truth's chunks, atomic writes' .tmp files."""
    return sorted(str(p.relative_to(out)) for p in out.rglob("*")
                  if p.name == "truth_chunks" or p.name.endswith(".tmp") or p.name.startswith(".write-check"))


def _stopped_result(out: Path, name: str) -> dict:
    result = json.loads((out / "result.json").read_text(encoding="utf-8"))
    assert result["passed"] is False and "provisional" not in result
    assert result["error"].startswith(f"signal: {name}"), result["error"]
    return result


@pytest.mark.slow
@pytest.mark.paced
def test_sigterm_to_a_hil_run_stops_the_onboard_and_ends_the_run_cleanly(tmp_path):
    out = tmp_path / "run"
    proc = _start(["flat_standing", "--mode", "hil", "--out", str(out)])
    try:
        onboard = _wait_for(lambda: _children(proc.pid), STARTED_S, "the onboard process", proc)
        _wait_for(lambda: _command_port(out / "onboard"), STARTED_S, "the onboard's ground link", proc)
        _wait_for(lambda: (out / "truth_chunks").is_dir(), STARTED_S, "the world to spill its truth", proc)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=ENDED_S)
    finally:
        stop(proc)
    assert proc.returncode == 128 + signal.SIGTERM, stdout + stderr
    assert "Traceback" not in stderr, stderr
    _stopped_result(out, "SIGTERM")
    assert "ERROR  signal: SIGTERM" in stdout
    assert _recording_replays(out / "recording.mcap") > 0
    assert not _alive(onboard), "the onboard outlived its run"
    assert _leftovers(out) == []
    summary = json.loads((out / "onboard" / "summary.json").read_text(encoding="utf-8"))
    assert summary["stopped_by"] == "signal"  # stopped by its pid, it wrote what it had


@pytest.mark.slow
def test_sigint_to_a_direct_run_ends_it_with_its_result_and_recording(tmp_path):
    out = tmp_path / "run"
    proc = _start(["flat_standing", "--mode", "direct", *LONG_DIRECT, "--out", str(out)])
    try:
        recording = out / "recording.mcap"
        _wait_for(lambda: recording.is_file() and recording.stat().st_size > 64 * 1024, STARTED_S,
                  "the recording's first chunks", proc)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=ENDED_S)
    finally:
        stop(proc)
    assert proc.returncode == 128 + signal.SIGINT, stdout + stderr
    assert "Traceback" not in stderr, stderr
    _stopped_result(out, "SIGINT")
    _recording_replays(out / "recording.mcap")
    assert _leftovers(out) == []


@pytest.mark.slow
def test_sigterm_to_a_suite_stops_its_runs_and_reports_them_and_those_not_run(tmp_path):
    out = tmp_path / "suite"
    proc = _start(["flat_standing", "flat_standing", "flat_standing", "--mode", "direct", *LONG_DIRECT,
                   "--jobs", "2", "--out", str(out)])
    try:
        runs = _wait_for(lambda: len(_children(proc.pid)) == 2 and _children(proc.pid), STARTED_S,
                         "two runs", proc)
        _wait_for(lambda: sum((p / "recording.mcap").is_file() for p in out.iterdir() if p.is_dir()) == 2,
                  STARTED_S, "both runs to record", proc)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=ENDED_S)
    finally:
        stop(proc)
    assert proc.returncode == 128 + signal.SIGTERM, stdout + stderr
    assert "stopped by SIGTERM" in stderr and "Traceback" not in stderr, stderr
    assert not _alive(runs), "a run outlived its suite"
    data = json.loads((out / "suite.json").read_text(encoding="utf-8"))
    assert (data["exit_code"], data["stopped_by"], data["verdict"]) == (143, "SIGTERM", "error")
    assert (data["counts"]["error"], data["counts"]["notrun"]) == (2, 1)
    for row in data["runs"]:
        if row["verdict"] == "error":
            assert row["error"].startswith("signal: SIGTERM"), row["error"]
            _stopped_result(Path(row["folder"]), "SIGTERM")
            _recording_replays(Path(row["folder"]) / "recording.mcap")
        else:
            assert row["verdict"] == "notrun" and row["error"].startswith("not run")
    junit = ET.parse(out / "junit.xml").getroot()
    assert junit.get("errors") == "2"
    assert len(junit.findall(".//testcase/skipped")) >= 1


def _check_disk_full(out: Path, disk: Path, done: subprocess.CompletedProcess) -> dict:
    assert done.returncode == 3, done.stdout + done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    assert "disk full: cannot write " + str(disk) in done.stderr and "bytes free" in done.stderr, done.stderr
    result = json.loads((out / "result.json").read_text(encoding="utf-8"))
    assert result["passed"] is False and "disk full: cannot write" in result["error"]
    assert "provisional" not in result
    recording = read_recording(out / "recording.mcap")
    assert not recording.damaged, recording.damage
    with open(out / "recording.mcap", "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == len(recording.messages)
    return result


@pytest.mark.slow
def test_a_disk_that_fills_during_a_direct_run_is_exit_3_with_its_result_and_a_readable_recording():
    with small_disk("160k") as disk:
        out = disk / "run"
        done = subprocess.run([script("rover-bench"), "run", "flat_standing", *SHORT, "--out", str(out)],
                              capture_output=True, text=True, timeout=600, check=False)
        _check_disk_full(out, disk, done)
        recording = read_recording(out / "recording.mcap")
        assert recording.complete and recording.messages  # cut at its last chunk, ended with a footer
        assert not (out / "truth.npz").exists() and not (out / "reconstruction.npz").exists()
        assert _leftovers(out) == []


@pytest.mark.slow
@pytest.mark.paced
def test_a_disk_that_fills_during_a_hil_run_is_exit_3_naming_the_onboards_file():
    with small_disk("12m") as disk:  # fills while the world spills its truth, or at the run's last files
        out = disk / "run"
        done = subprocess.run([script("rover-bench"), "run", "flat_standing", "--mode", "hil", *SHORT,
                               "--out", str(out)], capture_output=True, text=True, timeout=600, check=False)
        _check_disk_full(out, disk, done)
        assert _leftovers(out) == []
        onboard = json.loads((out / "onboard" / "summary.json").read_text(encoding="utf-8"))
        assert "provisional" not in onboard, "the onboard's summary had its room: it was written"
        if onboard["stopped_by"] == "disk_full":  # the onboard's shard filled the disk, not the truth
            assert "disk full: cannot write" in onboard["disk_full"], onboard
