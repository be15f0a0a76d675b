"""A scenario's [[commands]] in a HIL run, as a user runs it (``rover-bench run`` as a subprocess): each
command reaches the real rover-onboard signed with the run's key, through the relay and its uplink delay,
and the recording holds the command, the onboard's reply and the bench's record of both."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from estimator.protocols import recording as rc
from estimator.protocols.recording import read_recording
from estimator.protocols.telemetry import REJECT_REASONS, decode_command, decode_datagram, load_key_file
from estimator.protocols.telemetry.gate import key_secrets
from scenarios.runners.link import SCHEDULED_COMMAND
from tests.processes import run_scenario_text

pytestmark = [pytest.mark.paced, pytest.mark.slow]

SCENARIO = """
[scenario]
name = "scheduled_commands"
duration_s = 4
mode = "hil"
seed = 5

[tilt]
reference = "none"
plan = "hold"
start_deg = 40

[[faults]]
target = "link"
kind = "uplink_delay"
delay_s = 0.4
start_s = 0.0
duration_s = 1.5

[[commands]]
at_s = 0.5
command = "ack_alarm"
fields = { alarm_id = 65535 }
note = "in the delay"

[[commands]]
at_s = 2.5
command = "resume"
note = "the wheels are not held: refused not_applicable"

[[criteria]]
metric = "onboard_exit_code"
op = "=="
value = 0

[[criteria]]
metric = "commands_unanswered"
op = "=="
value = 0
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One short HIL run with two scheduled commands, the first one inside an uplink delay."""
    folder = tmp_path_factory.mktemp("commands_hil")
    return run_scenario_text(folder, "scheduled_commands", SCENARIO, timeout_s=900)


def test_each_command_reaches_the_onboard_and_its_reply_is_in_result_json(run: Path):
    result = json.loads((run / "result.json").read_text(encoding="utf-8"))
    assert result["error"] is None, result["error"]
    metrics = result["metrics"]
    assert metrics["commands_scheduled"] == metrics["commands_sent"] == metrics["commands_answered"] == 2
    assert (metrics["commands_accepted"], metrics["commands_refused"]) == (1, 1)
    assert metrics["command_held_max_s"] >= 0.4 - 1e-3, "the first command waited out the uplink delay"
    ack, resume = result["provenance"]["telemetry_link"]["commands"]
    origin = metrics["faults_origin_s"]
    assert ack["due_s"] == pytest.approx(origin + 0.5, abs=1e-6) and ack["sent_s"] >= ack["due_s"]
    assert ack["reply"]["accepted"] and ack["reply"]["reason"] == "none"
    assert resume["reply"]["reason"] == "not_applicable" and "not held" in resume["reply"]["detail"]
    summary = json.loads((run / "onboard" / "summary.json").read_text(encoding="utf-8"))["telemetry"]
    assert [(c["name"], c["cmd_seq"]) for c in summary["accepted"]] == [("ack_alarm", ack["cmd_seq"])]
    assert [c["cmd_seq"] for c in summary["rejected"]] == [resume["cmd_seq"]], "the onboard's own account"


def test_the_recording_holds_each_command_its_reply_and_the_benchs_record(run: Path):
    recording = read_recording(run / "recording.mcap")
    ring = load_key_file(run / "onboard" / "command.key")
    sent = [decode_command(m.data, ring) for m in recording.topic(rc.COMMANDS)]
    assert [c.name for c in sent] == ["ack_alarm", "resume"]
    assert sent[0]["alarm_id"] == 0xFFFF
    secrets = key_secrets(ring)
    packets = [p for m in recording.topic(rc.TELEMETRY) for p in decode_datagram(m.data, secrets)]
    replies = {p["cmd_seq"]: p for p in packets if p.name == "command_reply"}
    ack, resume = (replies[c.cmd_seq] for c in sent)
    assert ack["accepted"] == 1 and ack["command_apid"] == sent[0].apid
    assert REJECT_REASONS[resume["reason"]] == "not_applicable" and resume["accepted"] == 0
    records = [recording.metadata[k] for k in sorted(recording.metadata) if k.startswith(SCHEDULED_COMMAND)]
    assert [r["command"] for r in records] == ["ack_alarm", "resume"]
    assert [json.loads(r["cmd_seq"]) for r in records] == [c.cmd_seq for c in sent]
    assert json.loads(records[0]["reply"])["accepted"] is True
