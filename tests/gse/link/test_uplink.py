"""The ground's uplink: its sequence numbers kept per key across a restart (written before a command leaves),
an unanswered command sent again with the same bytes and reported after its last try, replies counted."""

from __future__ import annotations

import json
import socket

from estimator.protocols import telemetry as tm
from estimator.protocols.telemetry.keys import read_keys
from gse.link.uplink import Uplink, state_file_for

RING = read_keys(f"4:{bytes(range(9, 41)).hex()}")


def _rover() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(5)
    return s


def test_a_restarted_uplink_goes_on_from_its_saved_sequence_number(tmp_path):
    rover = _rover()
    state = state_file_for(RING, {"XDG_STATE_HOME": str(tmp_path)})
    assert state.parent == tmp_path / "rover-gse" and RING.signing.secret.hex() not in state.name
    first = Uplink(RING, f"127.0.0.1:{rover.getsockname()[1]}", state_file=state)
    try:
        seqs = [first.send("resume")[0] for _ in range(3)]
        raw = [rover.recv(4096) for _ in range(3)]
    finally:
        first.close()
    assert [tm.peek_command(r)[1] for r in raw] == seqs and tm.peek_key_id(raw[0]) == 4
    assert json.loads(state.read_text()) == {"next_seq": seqs[-1] + 1} and state.stat().st_mode & 0o077 == 0
    again = Uplink(RING, f"127.0.0.1:{rover.getsockname()[1]}", state_file=state)
    try:
        assert again.next_seq == seqs[-1] + 1
    finally:
        again.close()
        rover.close()


def test_an_unanswered_command_is_sent_again_then_reported_and_a_reply_ends_the_wait():
    rover = _rover()
    up = Uplink(RING, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=70, reply_timeout_s=1.0, tries=2)
    try:
        seq, packet = up.send("stop_wheels")
        sent_s = up.pending[seq].sent_s
        assert up.overdue(sent_s + 0.5) == []
        again = f"stop_wheels seq {seq}: no reply in 1 s, sent again (try 2 of 2)"
        assert up.overdue(sent_s + 1.0) == [again]
        assert rover.recv(4096) == packet and rover.recv(4096) == packet      # the same bytes: it runs once
        notes = up.overdue(sent_s + 2.5)
        assert notes and notes[0].startswith(f"stop_wheels seq {seq}: NO REPLY from the rover after 2 tries")
        assert seq not in up.pending and up.unanswered[0].cmd_seq == seq
        seq, _ = up.send("resume")
        reply = {"command_apid": tm.definition("resume", "tc").apid, "cmd_seq": seq, "accepted": 0,
                 "reason": 2, "rejected_total": 1, "detail": ""}
        assert up.answered(reply) and not up.answered(reply)       # counted once; another's is not ours
        assert up.replies == {"old_sequence": 1} and up.overdue(1e12) == []
    finally:
        up.close()
        rover.close()
