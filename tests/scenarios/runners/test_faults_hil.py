"""A scenario's [[faults]] in a HIL run, as a user runs it (``rover-bench run`` as a subprocess): the plan is
armed at the onboard's first command, each begin and end is in the recording as a bench-only record at
its scheduled simulated time, the bench's fault log is in result.json, and the fault metrics are there."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from estimator.protocols.recording import read_recording
from scenarios.runners.hil import FAULT_EDGE
from tests.processes import run_scenario_text

pytestmark = [pytest.mark.paced, pytest.mark.slow]

SCENARIO = """
[scenario]
name = "fault_edges"
duration_s = 4
mode = "hil"
seed = 5

[tilt]
reference = "none"
plan = "hold"
start_deg = 40

[[faults]]
target = "lrf"
kind = "drop"
rate = 0.3
start_s = 1.0
duration_s = 2.0

[[criteria]]
metric = "lines_accounted"
op = "=="
value = 1

[[criteria]]
metric = "onboard_exit_code"
op = "=="
value = 0
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One short HIL run of a scenario with a 2 s window of dropped scans."""
    folder = tmp_path_factory.mktemp("faults_hil")
    return run_scenario_text(folder, "fault_edges", SCENARIO, timeout_s=600)


def test_the_plan_is_armed_at_the_first_command_and_logged_in_result_json(run: Path):
    result = json.loads((run / "result.json").read_text(encoding="utf-8"))
    assert result["error"] is None, result["error"]
    metrics, (fault,) = result["metrics"], result["faults"]
    origin = metrics["faults_origin_s"]
    assert 0.0 < origin <= metrics["drive_start_s"]
    assert fault["kind"] == "drop" and fault["target"] == "lrf"
    assert fault["begin_s"] == pytest.approx(origin + 1.0, abs=1e-6)
    assert fault["end_s"] == pytest.approx(origin + 3.0, abs=1e-6)
    assert fault["effects"]["scans_dropped"] > 0
    assert metrics["faults_scheduled"] == 1 and metrics["onboard_exit_code"] == 0
    assert metrics["bench_scans_dropped"] == fault["effects"]["scans_dropped"]
    for name in ("lines_accounted", "onboard_lines_emitted", "bench_lines_emitted", "lines_used_during_fault",
                 "fault_recover_s", "onboard_stopped_by", "onboard_failure"):
        assert name in metrics, name


def test_each_edge_is_a_bench_only_record_of_the_recording_at_its_scheduled_time(run: Path):
    result = json.loads((run / "result.json").read_text(encoding="utf-8"))
    fault = result["faults"][0]
    recording = read_recording(run / "recording.mcap")
    edges = [recording.metadata[name] for name in sorted(recording.metadata) if name.startswith(FAULT_EDGE)]
    assert [(e["edge"], e["fault"]) for e in edges] == [("begin", "lrf.drop"), ("end", "lrf.drop")]
    assert float(edges[0]["t_s"]) == pytest.approx(fault["begin_s"], abs=1e-6)
    assert float(edges[1]["t_s"]) == pytest.approx(fault["end_s"], abs=1e-6)
    assert float(edges[1]["monotonic_s"]) > float(edges[0]["monotonic_s"])
    assert json.loads(recording.metadata["faults"]["report"])[0]["effects"] == fault["effects"]
    assert json.loads((run / "faults.json").read_text(encoding="utf-8")) == result["faults"]
    assert result["outputs"]["faults"] == str(run / "faults.json")
