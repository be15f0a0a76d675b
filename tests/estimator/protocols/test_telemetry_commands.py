"""Commands: HMAC-SHA256 tags computed independently, the gate's replay protection, key parsing."""

from __future__ import annotations

import hashlib
import hmac
import struct

import pytest

from estimator.errors import ConfigError, PacketError
from estimator.protocols import telemetry as tm

KEY = bytes(range(32))


def test_golden_command_bytes() -> None:
    raw = tm.encode_command("set_scanning", 258, KEY, {"on": 1})
    body = struct.pack(">HHH", (1 << 12) | (1 << 11) | 0x1C4, (0b11 << 14) | 258, 8 + 1 + 32 - 1)
    body += struct.pack(">I4xB", 258, 1)
    assert raw == body + hmac.new(KEY, body, hashlib.sha256).digest()
    cmd = tm.decode_command(raw, KEY)
    assert (cmd.name, cmd.cmd_seq, cmd["on"], cmd.apid) == ("set_scanning", 258, 1, 0x1C4)
    assert tm.peek_command(raw) == (0x1C4, 258)


def test_gate_refuses_bad_tag_old_sequence_and_counts() -> None:
    gate = tm.CommandGate(KEY)
    assert gate.check(tm.encode_command("stop_wheels", 5, KEY)).name == "stop_wheels"
    for raw, reason in [(tm.encode_command("resume", 6, b"x" * 32), "bad_tag"),
                        (tm.encode_command("resume", 5, KEY), "old_sequence"),
                        (tm.encode_command("resume", 4, KEY), "old_sequence"),
                        (tm.encode_command("resume", 9, KEY)[:-1], "truncated"),
                        (tm.encode_packet("alarm_event", 0.0, {"alarm_id": 0, "level": 1, "previous_level": 0,
                                                               "value": 0, "threshold": 0, "sigma": 0,
                                                               "persist_s": 0}), "malformed")]:
        with pytest.raises(PacketError) as err:
            gate.check(raw)
        assert err.value.reason == reason
    ack = gate.check(tm.encode_command("ack_alarm", 7, KEY, {"alarm_id": tm.ALL_ALARMS}))
    assert ack["alarm_id"] == 0xFFFF
    assert gate.accepted == 2 and gate.rejected_total == 5 and gate.rejected["old_sequence"] == 2


def test_altered_byte_is_refused() -> None:
    raw = bytearray(tm.encode_command("set_scanning", 1, KEY, {"on": 1}))
    raw[14] = 0
    with pytest.raises(PacketError) as err:
        tm.decode_command(bytes(raw), KEY)
    assert err.value.reason == "bad_tag"


def test_parse_key() -> None:
    assert tm.parse_key(" " + KEY.hex() + "\n") == KEY
    for bad in ("zz" * 16, "ab" * 8, "abc", b"\xff" * 40):
        with pytest.raises(ConfigError, match="command key"):
            tm.parse_key(bad)
