"""The command window persisted beside the outputs: read back by the next start, per key (by fingerprint,
never the key itself), saved before a command takes effect, and a damaged file stops the start."""

from __future__ import annotations

import json

import pytest

from estimator.errors import ConfigError, PacketError
from estimator.onboard.ground.replay_state import ReplayState, fingerprint
from estimator.protocols.telemetry.commands import CommandGate, encode_command
from estimator.protocols.telemetry.keys import CommandKey, KeyRing

KEY, OTHER = bytes(range(1, 33)), bytes(range(50, 82))


def _gate(path, ring):
    state = ReplayState(path, ring)
    return CommandGate(ring, state.windows, state.commit), state


def test_a_restarted_gate_refuses_what_the_last_one_accepted(tmp_path):
    ring = KeyRing((CommandKey(0, KEY),))
    gate, state = _gate(tmp_path / "w.json", ring)
    sent = [encode_command("stop_wheels", seq, KEY) for seq in (100, 101, 105)]
    for raw in sent:
        gate.check(raw)
    assert state.saves == 3
    text = (tmp_path / "w.json").read_text()
    assert KEY.hex() not in text and json.loads(text)["keys"]["0"] == {"fingerprint": fingerprint(KEY),
                                                                       "last_seq": 105}
    again, _ = _gate(tmp_path / "w.json", ring)
    for raw in sent:
        with pytest.raises(PacketError) as err:
            again.check(raw)
        assert err.value.reason == "old_sequence"
    assert again.check(encode_command("resume", 106, KEY)).cmd_seq == 106


def test_a_new_key_under_the_same_id_starts_a_fresh_window_and_the_old_entry_stays(tmp_path):
    gate, _ = _gate(tmp_path / "w.json", KeyRing((CommandKey(0, KEY),)))
    gate.check(encode_command("resume", 900, KEY))
    other, _ = _gate(tmp_path / "w.json", KeyRing((CommandKey(0, OTHER),)))
    assert other.windows == {} and other.check(encode_command("resume", 5, OTHER)).cmd_seq == 5
    back, _ = _gate(tmp_path / "w.json", KeyRing((CommandKey(0, KEY),)))
    assert back.windows == {}  # the entry of id 0 now names OTHER: KEY's window went with the rotation


@pytest.mark.parametrize("text", ["{", '{"keys": {"0": {"fingerprint": "x"}}}', '{"keys": []}',
                                  '{"keys": {"0": {"fingerprint": "x", "last_seq": -1}}}'])
def test_a_damaged_window_file_stops_the_start_naming_it(tmp_path, text):
    (tmp_path / "w.json").write_text(text)
    with pytest.raises(ConfigError, match=r"replay_state_file .*w\.json"):
        ReplayState(tmp_path / "w.json", KeyRing((CommandKey(0, KEY),)))


def test_a_window_that_cannot_be_saved_refuses_the_command(tmp_path):
    (tmp_path / "file").write_text("")  # the state's folder is a file: no write succeeds, even as root
    gate, _ = _gate(tmp_path / "file" / "w.json", KeyRing((CommandKey(0, KEY),)))
    with pytest.raises(PacketError) as err:
        gate.check(encode_command("resume", 1, KEY))
    assert err.value.reason == "state_not_saved" and gate.windows == {}
