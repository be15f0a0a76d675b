"""Command keys and the gate's window: the key file's checks (as ssh checks a private key), key ids for
rotation, a command under an unknown key id, a sequence jump beyond the window, the commit hook."""

from __future__ import annotations

import os
import struct

import pytest

from estimator.errors import ConfigError, PacketError
from estimator.protocols.telemetry.commands import (
    MAX_CMD_SEQ,
    SEQUENCE_WINDOW,
    CommandGate,
    decode_command,
    encode_command,
    peek_key_id,
)
from estimator.protocols.telemetry.keys import CommandKey, KeyRing, load_key, load_key_file, read_keys

OLD, NEW = bytes(range(32)), bytes(range(100, 132))


def _file(path, text: str | bytes, mode: int = 0o600):
    path.write_bytes(text if isinstance(text, bytes) else text.encode("ascii"))
    path.chmod(mode)
    return path


def test_plain_hex_is_key_id_0_and_id_lines_make_a_ring_signed_with_the_highest_id(tmp_path):
    ring = load_key_file(_file(tmp_path / "k", OLD.hex() + "\n"))
    assert ring.ids == (0,) and ring.signing.secret == OLD
    ring = load_key_file(_file(tmp_path / "r", f"# rotation\n1:{OLD.hex()}\n\n7:{NEW.hex()}\n"))
    assert ring.ids == (1, 7) and ring.signing == CommandKey(7, NEW) and ring.get(1).secret == OLD
    assert OLD.hex() not in repr(ring)                             # a key never shows in a log line
    assert load_key(None, "K", {"K": f"3:{NEW.hex()}"}).signing.key_id == 3
    assert load_key(None, "K", {}) is None and load_key() is None
    with pytest.raises(ConfigError, match="no such environment variable"):
        load_key(None, "K", {}, env_required=True)


@pytest.mark.parametrize(("text", "mode", "message"), [
    (OLD.hex(), 0o644, r"mode 0644 lets group or others read or write the key; allowed 0600 or 0400"),
    (OLD.hex(), 0o660, r"mode 0660 lets group or others"),
    ("ab" * 15, 0o600, r"15 bytes, allowed at least 16"),
    ("00" * 32, 0o600, r"every byte is 0x00, allowed random bytes"),
    ("ff" * 32, 0o400, r"every byte is 0xff"),
    (b"\xff\xfe" + OLD.hex().encode(), 0o600, r"not ASCII text \(byte 0xff at offset 0\)"),
    ("zz" * 16, 0o600, r"allowed hex digits only"),
    (f"1:{OLD.hex()}\n1:{NEW.hex()}", 0o600, r"key id 1 given twice"),
    (f"70000:{OLD.hex()}", 0o600, r"allowed ID:HEX with ID a decimal 0..65535"),
    ("", 0o600, r"empty"),
])
def test_a_bad_key_file_is_refused_naming_the_file_what_was_found_and_what_is_allowed(tmp_path, text, mode,
                                                                                       message):
    path = _file(tmp_path / "command.key", text, mode)
    with pytest.raises(ConfigError, match=message) as err:
        load_key_file(path)
    assert str(path) in str(err.value)


def test_a_fifo_or_a_folder_is_refused_without_waiting(tmp_path):
    os.mkfifo(tmp_path / "fifo", 0o600)
    with pytest.raises(ConfigError, match="not a regular file"):
        load_key_file(tmp_path / "fifo")
    with pytest.raises(ConfigError, match=r"cannot be read|not a regular file"):
        load_key_file(tmp_path)
    with pytest.raises(ConfigError, match="cannot be read"):
        load_key_file(tmp_path / "missing")


def test_the_command_names_its_key_id_and_an_unknown_id_is_refused():
    ring = read_keys(f"1:{OLD.hex()}\n2:{NEW.hex()}")
    raw = encode_command("stop_wheels", 10, ring)
    assert peek_key_id(raw) == 2 and decode_command(raw, ring).key_id == 2
    assert decode_command(encode_command("resume", 11, CommandKey(1, OLD)), ring).key_id == 1
    with pytest.raises(PacketError) as err:
        decode_command(encode_command("resume", 12, CommandKey(9, NEW)), ring)
    assert err.value.reason == "unknown_key"
    with pytest.raises(PacketError) as err:                      # the id of one key, the tag of another
        decode_command(encode_command("resume", 12, CommandKey(1, NEW)), ring)
    assert err.value.reason == "bad_tag"
    assert encode_command("resume", 3, OLD) == encode_command("resume", 3, CommandKey(0, OLD))


def test_a_jump_beyond_the_window_is_refused_and_later_commands_still_pass():
    gate = CommandGate(KeyRing((CommandKey(0, OLD),)))
    gate.check(encode_command("stop_wheels", 1000, OLD))
    for seq in (MAX_CMD_SEQ, 1000 + SEQUENCE_WINDOW + 1):
        with pytest.raises(PacketError) as err:
            gate.check(encode_command("resume", seq, OLD))
        assert err.value.reason == "sequence_out_of_window"
    assert gate.check(encode_command("resume", 1000 + SEQUENCE_WINDOW, OLD)).cmd_seq == 1000 + SEQUENCE_WINDOW
    fresh = CommandGate(OLD)                                     # a fresh window: the top is out of reach
    with pytest.raises(PacketError, match="beyond the window"):
        fresh.check(encode_command("resume", MAX_CMD_SEQ, OLD))
    assert gate.rejected == {"sequence_out_of_window": 2}


def test_windows_are_per_key_and_a_failed_commit_refuses_the_command_without_moving_the_window():
    ring = read_keys(f"1:{OLD.hex()}\n2:{NEW.hex()}")
    saved: list[tuple[int, int]] = []
    gate = CommandGate(ring, {1: 500}, lambda kid, seq: saved.append((kid, seq)))
    with pytest.raises(PacketError, match="not above the last accepted 500"):
        gate.check(encode_command("resume", 500, CommandKey(1, OLD)))
    assert gate.check(encode_command("resume", 5, ring)).cmd_seq == 5   # key 2: a window of its own
    assert saved == [(2, 5)] and gate.windows == {1: 500, 2: 5}

    def full(kid: int, seq: int) -> None:
        raise PacketError("no room", b"", "state_not_saved")

    gate.commit = full
    with pytest.raises(PacketError) as err:
        gate.check(encode_command("resume", 6, ring))
    assert err.value.reason == "state_not_saved" and gate.windows[2] == 5


def test_missing_wrong_truncated_and_replayed_tags_are_refused_each_by_its_reason():
    gate = CommandGate(OLD)
    good = encode_command("set_scanning", 40, OLD, {"on": 1})
    untagged = bytearray(good[:-32])                      # no tag, its length field saying so
    struct.pack_into(">H", untagged, 4, len(untagged) - 7)
    cases = [(bytes(untagged), "bad_length"), (good[:-32], "truncated"), (good[:-1], "truncated"),
             (good[:-32] + bytes(32), "bad_tag"),
             (encode_command("set_scanning", 40, NEW, {"on": 1}), "bad_tag")]
    for raw, reason in cases:
        with pytest.raises(PacketError) as err:
            gate.check(raw)
        assert err.value.reason == reason, (raw.hex(), err.value)
    assert gate.check(good).cmd_seq == 40
    with pytest.raises(PacketError) as err:
        gate.check(good)                                   # the same bytes again
    assert err.value.reason == "old_sequence"
    assert gate.rejected == {"bad_length": 1, "truncated": 2, "bad_tag": 2, "old_sequence": 1}
