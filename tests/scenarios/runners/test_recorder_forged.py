"""The run's recorder verifies the downlink as the ground tool does: `rover-bench run` (HIL) with forged
telemetry sent to its recorder port from a plain UDP socket (an untagged STUCK alarm, one tagged with
another key, one from 127.0.0.3); none enters the recording, result.json counts each by reason, and every
packet recorded on /telemetry carries a valid tag of the run's key (the onboard tags its downlink)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess

import pytest

from estimator.protocols import recording as rc
from estimator.protocols import telemetry as tm
from estimator.protocols.telemetry.examples import DEFAULTS
from estimator.protocols.telemetry.keys import load_key_file
from tests.processes import child, script, wait_for_file

pytestmark = pytest.mark.paced
MARK = 4242
"""alarm_id of the forged alarms (no run of the onboard reaches it)."""


def _send(address: tuple[str, int], data: bytes, source: str = "127.0.0.1") -> None:
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        tx.bind((source, 0))
        tx.sendto(data, address)
    finally:
        tx.close()


@pytest.mark.slow
def test_forged_telemetry_sent_to_the_recorder_is_counted_and_never_recorded(tmp_path):
    out = tmp_path / "run"
    stuck = dict(DEFAULTS["alarm_event"], alarm_id=MARK, level=3, previous_level=0, value=0.95, threshold=0.9)
    cmd = [script("rover-bench"), "run", "flat_standing", "--mode", "hil", "--speed", "2", "--out", str(out)]
    with child(cmd, how=signal.SIGKILL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT) as proc:
        wait_for_file(out / "onboard" / "endpoints.json", 120, proc)       # the onboard is up, with its key
        host, _, port = json.loads((out / "endpoints.json").read_text())["recorder"].rpartition(":")
        recorder = (host, int(port))
        key = load_key_file(out / "onboard" / "command.key").signing.secret
        _send(recorder, tm.encode_packet("alarm_event", 1.0, stuck))                               # no tag
        _send(recorder, tm.encode_packet("alarm_event", 1.0, stuck, key=os.urandom(32)))          # bad tag
        _send(recorder, tm.encode_packet("alarm_event", 1.0, stuck, key=key), source="127.0.0.3")  # elsewhere
        _send(recorder, b"\x09\x05" + bytes(40_000))                                               # oversized
        log, _ = proc.communicate(timeout=300)
    assert proc.returncode in (0, 1), log.decode(errors="replace")[-3000:]
    link = json.loads((out / "result.json").read_text())["provenance"]["telemetry_link"]
    assert link["authenticated"] is True
    assert link["refused"]["no_tag"] == 1 and link["refused"]["bad_tag"] == 1
    assert link["refused"]["wrong_source"] == 1 and sum(link["refused"].values()) == 4, link
    recorded = rc.read_recording(out / "recording.mcap").topic(rc.TELEMETRY)
    assert len(recorded) == link["recorded"] > 0
    packets = [tm.decode_packet(m.data, key) for m in recorded]      # every one tagged with the run's key
    assert not [p for p in packets if p.name == "alarm_event" and p["alarm_id"] == MARK]
    bench = rc.read_recording(out / "recording.mcap").topic(rc.BENCH)
    assert bench and all(tm.decode_packet(m.data, key).tagged for m in bench)
