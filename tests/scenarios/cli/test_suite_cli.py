"""`rover-bench run A B C` and `rover-bench run --suite FILE`, as a user's CI runs them: the console script
in a child process, short direct runs of flat_standing, the verdict in the exit code, suite.json and
junit.xml. Exit 0 every run passed, 1 a run failed, 2 bad input (nothing ran, no folder made), 3 a run
could not run (3 wins over 1)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from scenarios.format.loader import loads_scenario
from scenarios.suite.overrides import load
from tests.processes import script, stop

SHORT = ["--set", "scenario.duration_s=3", "--set", "tilt.start_deg=40"]
"""flat_standing in a few seconds: a 3 s moving part, one 40 -> 20 deg sweep."""
SHORT_SET = '{ "scenario.duration_s" = 3.0, "tilt.start_deg" = 40.0 }'
NOISY_SET = '{ "scenario.duration_s" = 3.0, "tilt.start_deg" = 40.0, "lrf.noise_mm" = 60.0 }'
"""60 mm of range noise: the compensated mesh error (limit 5 mm) is about 45 mm."""


def rover_bench(*args: str, timeout_s: float = 300.0) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, CI="true")
    return subprocess.run([script("rover-bench"), *args], capture_output=True, text=True, timeout=timeout_s,
                          env=env, check=False)


def write_suite(path: Path, runs: str, name: str = "mini") -> Path:
    path.write_text(f'[suite]\nname = "{name}"\ndescription = "short direct runs"\n{runs}')
    return path


def read(path: Path) -> dict:
    return json.loads(path.read_text())


@pytest.mark.parametrize(("args", "said"), [
    (["flat_standing", "ramp_pitch", "--set", "rover.sped=1"],
     "--set rover.sped=1: unknown key; valid keys: build, speed_m_s, stops"),
    (["flat_standing", "--set", "rover.speed_m_s=0.9"],
     "--set rover.speed_m_s=0.9: 0.9 is out of range; allowed 0 <= value <= 0.05"),
    (["flat_standing", "--set", "tilt.plan=hld", "flat_standing"],
     "'hld' is not a valid choice; allowed: 'sweep', 'hold', 'nod'"),
    (["flat_standing", "no_such_scenario"],
     "unknown scenario 'no_such_scenario'; known scenarios: flat_standing"),
    (["--suite", "nightly"], "--suite 'nightly': unknown suite; installed suites: ci, faults"),
    (["flat_standing", "--jobs", "2"], "--jobs and --timeout apply to a suite"),
    (["flat_standing", "flat_standing", "--telemetry-to", "127.0.0.1:9"],
     "--telemetry-to: applies to one run"),
    (["flat_standing", "flat_standing", "--key-file", "/dev/null/key"],
     "--key-file /dev/null/key: command key file /dev/null/key: cannot be read"),
    ([], "give a scenario"),
])
def test_bad_input_exits_2_before_any_run(tmp_path, args, said):
    out = tmp_path / "out"
    done = rover_bench("run", *args, "--out", str(out))
    assert done.returncode == 2, done.stderr
    assert said in done.stderr and not out.exists()


def test_a_suite_naming_a_missing_scenario_or_an_extends_of_a_missing_name_exits_2(tmp_path):
    (tmp_path / "child.toml").write_text('extends = "no_such_base"\n[scenario]\nname = "child"\n')
    suite = write_suite(tmp_path / "s.toml", '[[runs]]\nscenario = "flat_standing"\n'
                        '[[runs]]\nscenario = "gone"\n[[runs]]\nscenario = "child.toml"\n')
    done = rover_bench("run", "--suite", str(suite), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert "run 2 (gone): unknown scenario 'gone'" in done.stderr
    assert "extends: 'no_such_base' is not a library file" in done.stderr
    assert not (tmp_path / "out").exists()


def test_an_empty_include_exits_2_naming_it(tmp_path):
    suite = write_suite(tmp_path / "faults.toml", "", name="faults").read_text()
    path = tmp_path / "suites" / "faults.toml"
    path.parent.mkdir()
    path.write_text(suite.replace('description', 'include = ["../library/faults/*.toml"]\ndescription'))
    done = rover_bench("run", "--suite", str(path), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert "suite.include[0]: '../library/faults/*.toml' matches no scenario file" in done.stderr


@pytest.mark.slow
def test_one_scenario_keeps_its_layout_and_records_provenance(tmp_path):
    out = tmp_path / "one"
    done = rover_bench("run", "flat_standing", "--mode", "direct", *SHORT, "--out", str(out))
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.startswith("PASS  flat_standing") and not (out / "suite.json").exists()
    data = read(out / "result.json")
    assert list(data)[:-1] == ["scenario", "passed", "seed", "mode", "criteria", "metrics", "outputs",
                               "duration_wall_s", "error", "seeds"]
    prov = data["provenance"]
    scenario = loads_scenario(prov["scenario"]["toml"])
    assert scenario.duration_s == 3.0 and scenario.tilt.start_deg == 40.0
    sets = [("scenario.duration_s", 3), ("tilt.start_deg", 40)]
    assert scenario == load("flat_standing", sets, mode="direct")
    assert prov["scenario"]["sha256"] == hashlib.sha256(prov["scenario"]["toml"].encode()).hexdigest()
    assert prov["scenario"]["overrides"] == {"scenario.duration_s": 3, "tilt.start_deg": 40}
    assert prov["seeds"] == data["seeds"] and prov["seed"] == 0
    assert prov["project"]["version"] and prov["project"]["commit"]
    assert set(prov["software"]["libraries"]) >= {"numpy", "pybullet", "python-can", "pyserial"}
    assert prov["host"]["cpu_count"] == os.cpu_count() and len(prov["host"]["loadavg_1_5_15"]) == 3
    assert prov["durations"]["wall_s"] > 0 and prov["durations"]["simulated_s"] > 3.0


@pytest.mark.slow
def test_a_suite_on_two_jobs_runs_in_parallel_and_reports_each_run(tmp_path):
    suite = write_suite(tmp_path / "mini.toml", f"""
[[runs]]
scenario = "flat_standing"
seeds = [0, 1]
set = {SHORT_SET}

[[runs]]
scenario = "flat_standing"
name = "noisy"
set = {NOISY_SET}
""")
    out = tmp_path / "suite"
    done = rover_bench("run", "--suite", str(suite), "--out", str(out), "--jobs", "2")
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == f"suite mini: 3 runs on 2 jobs -> {out}"
    assert sorted(line.split()[1] for line in lines[1:4]) == ["FAIL", "PASS", "PASS"]  # CI=true: plain lines
    assert "noisy                FAIL     compensated_mesh_error_mm measured" in done.stdout
    assert lines[-1].startswith("FAIL  2 passed, 1 failed, 0 errors")
    data = read(out / "suite.json")
    runs = {r["name"]: r for r in data["runs"]}
    assert list(runs) == ["flat_standing-seed0", "flat_standing-seed1", "noisy"]
    assert [r["verdict"] for r in runs.values()] == ["pass", "pass", "fail"] and data["exit_code"] == 1
    failed = runs["noisy"]["failed"][0]
    assert failed["metric"] == "compensated_mesh_error_mm"
    assert failed["limit"] == 5.0 and failed["measured"] > 5
    for name, row in runs.items():
        result = read(out / name / "result.json")
        assert row["folder"] == str(out / name) and result["seed"] == row["seed"] and "provenance" in result
        assert row["wall_s"] == result["duration_wall_s"]
    # two at a time: the suite took less than its runs one after the other, and two runs overlapped
    assert data["wall_s"] < sum(r["process_wall_s"] for r in runs.values())
    first, second = sorted(runs.values(), key=lambda r: r["started_s"])[:2]
    assert second["started_s"] < first["started_s"] + first["process_wall_s"]
    root = ET.parse(out / "junit.xml").getroot()
    cases = {c.get("name"): c for c in root.iter("testcase")}
    assert set(cases) == {f"{n}.compensated_mesh_error_mm" for n in runs}
    failure = cases["noisy.compensated_mesh_error_mm"].find("failure")
    assert failure is not None and failure.get("message").startswith("measured ")
    assert failure.get("message").endswith(", limit <= 5")
    assert f"[[ATTACHMENT|{out / 'noisy' / 'result.json'}]]" in cases["noisy.compensated_mesh_error_mm"].find(
        "system-out").text


@pytest.mark.slow
def test_a_run_that_crashes_is_an_error_row_and_3_wins_over_1(tmp_path):
    suite = write_suite(tmp_path / "mini.toml", f"""
[[runs]]
scenario = "flat_standing"
name = "crash"
set = {SHORT_SET}

[[runs]]
scenario = "flat_standing"
name = "noisy"
set = {NOISY_SET}
""")
    out = tmp_path / "suite"
    (out / "crash").mkdir(parents=True)
    (out / "crash" / "onboard").write_text("a file where the runner makes its onboard folder")
    done = rover_bench("run", "--suite", str(suite), "--out", str(out))
    assert done.returncode == 3, done.stdout + done.stderr
    data = read(out / "suite.json")
    crash, noisy = data["runs"]
    assert (crash["verdict"], noisy["verdict"], data["counts"]) == ("error", "fail",
                                                                    {"pass": 0, "fail": 1, "error": 1,
                                                                     "xfail": 0, "xpass": 0, "notrun": 0})
    assert "FileExistsError" in crash["error"] and "Traceback (most recent call last)" in crash["traceback"]
    root = ET.parse(out / "junit.xml").getroot()
    error = root.find("testsuite[@name='crash']/testcase[@name='crash.run']/error")
    assert error is not None and "FileExistsError" in error.text and "Traceback" in error.text
    assert root.find("testsuite[@name='noisy']/testcase/failure") is not None


@pytest.mark.slow
def test_a_run_past_its_timeout_is_stopped_and_is_an_error_with_a_result(tmp_path):
    out = tmp_path / "suite"
    done = rover_bench("run", "flat_standing", "flat_standing", *SHORT, "--timeout", "1", "--out", str(out))
    assert done.returncode == 3
    data = read(out / "suite.json")
    assert [r["name"] for r in data["runs"]] == ["flat_standing", "flat_standing-2"]
    for row in data["runs"]:
        result = read(Path(row["result"]))
        assert row["verdict"] == "error" and "timed out after 1 s" in row["error"]
        assert result["passed"] is False and "timed out" in result["error"] and "provenance" in result


@pytest.mark.slow
def test_sigterm_stops_every_run_and_exits_143(tmp_path):
    env = dict(os.environ, CI="true")
    command = [script("rover-bench"), "run", "flat_standing", "flat_standing", "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline, kids = time.monotonic() + 60, []
        while time.monotonic() < deadline and len(kids) < 2:
            time.sleep(0.2)
            kids = children(proc.pid)
        assert len(kids) == 2, "the two runs did not start"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        stop(proc)
    assert proc.returncode == 128 + signal.SIGTERM and "stopped by SIGTERM: the runs going" in err
    assert read(tmp_path / "out" / "suite.json")["stopped_by"] == "SIGTERM"  # more: test_clean_ends.py
    assert not [k for k in kids if Path(f"/proc/{k}").exists()], "a run outlived its suite"


def children(pid: int) -> list[str]:
    """The child processes of every thread of a process (the suite starts its runs from worker threads)."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out += (task / "children").read_text().split()
        except OSError:
            continue
    return out


def test_a_known_failure_passes_the_suite_and_a_listed_run_that_passes_fails_it(tmp_path):
    runs = f"""
[[runs]]
scenario = "flat_standing"
name = "noisy"
set = {NOISY_SET}

[[runs]]
scenario = "flat_standing"
name = "quiet"
set = {SHORT_SET}

[[known_failures]]
run = "noisy"
reason = "range noise over the mesh limit"
"""
    out = tmp_path / "known"
    done = rover_bench("run", "--suite", str(write_suite(tmp_path / "known.toml", runs)), "--out", str(out))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "XFAIL" in done.stdout and "known failure (range noise over the mesh limit)" in done.stdout
    assert read(out / "suite.json")["counts"]["xfail"] == 1
    skipped = ET.parse(out / "junit.xml").getroot().find("testsuite[@name='noisy']/testcase/skipped")
    assert skipped is not None and "measured" in skipped.get("message")

    listed_quiet = runs + '\n[[known_failures]]\nrun = "quiet"\nreason = "was broken"\n'
    again = tmp_path / "again"
    done = rover_bench("run", "--suite", str(write_suite(tmp_path / "again.toml", listed_quiet)),
                       "--out", str(again))
    assert done.returncode == 1, done.stdout + done.stderr
    assert read(again / "suite.json")["counts"]["xpass"] == 1

    bad = runs + '\n[[known_failures]]\nrun = "nobody"\nreason = "x"\n'
    done = rover_bench("run", "--suite", str(write_suite(tmp_path / "bad.toml", bad)), "--out",
                       str(tmp_path / "bad"))
    assert done.returncode == 2 and "known_failures names no run of the suite: nobody" in done.stderr
    assert not (tmp_path / "bad").exists()
