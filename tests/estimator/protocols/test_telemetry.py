"""Telemetry codec: golden bytes from the CCSDS 133.0-B-2 layout, round trips, bad input."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from estimator.errors import ConfigError, PacketError
from estimator.protocols import telemetry as tm
from estimator.protocols.telemetry.document import markdown

ALARM = {"alarm_id": 1, "level": 2, "previous_level": 1, "value": 0.5, "threshold": 0.5, "sigma": 0.25,
         "persist_s": 0.375}


def ccsds_header(tc: bool, apid: int, seq: int, data_field_bytes: int) -> bytes:
    """The primary header written from the standard's bit layout (independent of the codec)."""
    word0 = (0 << 13) | (int(tc) << 12) | (1 << 11) | apid
    word1 = (0b11 << 14) | seq
    return struct.pack(">HHH", word0, word1, data_field_bytes - 1)


def test_alarm_event_golden_bytes() -> None:
    raw = tm.encode_packet("alarm_event", 12.5, ALARM, seq_count=5)
    golden = bytes.fromhex("0902" "c005" "001b" "0000000000bebc20" "0001" "02" "01"
                           "3f000000" "3f000000" "3e800000" "3ec00000")
    assert raw == golden
    assert raw[:6] == ccsds_header(False, 0x102, 5, 28)


def test_golden_header_of_every_kind() -> None:
    for d in tm.PACKETS.values():
        values = {f.name: ("" if f.type.startswith("str") else (0,) * f.count if f.count > 1 else 0)
                  for f in d.fields}
        if d.kind == "tm":
            raw = tm.encode_packet(d.name, 1.0, values, seq_count=7)
        else:
            raw = tm.encode_command(d.name, 7, b"k" * 32, values)
        assert raw[:6] == ccsds_header(d.kind == "tc", d.apid, 7, len(raw) - 6), d.name
        assert len(raw) == d.packet_bytes


def test_decode_golden_packet() -> None:
    golden = ccsds_header(False, 0x102, 9, 28) + struct.pack(">qHBBffff", -2_000_000, 3, 3, 2, 0.9, 0.9,
                                                             0.125, 0.3)
    pkt = tm.decode_packet(golden)
    assert (pkt.name, pkt.apid, pkt.seq_count, pkt.t_s) == ("alarm_event", 0x102, 9, -2.0)
    assert pkt["level"] == 3 and pkt["sigma"] == 0.125 and not pkt.bench_only


@given(st.floats(-1e6, 1e6), st.floats(allow_nan=True, allow_infinity=False, width=32),
       st.integers(0, 16383), st.text(alphabet="abcdefgh_ ", max_size=24))
def test_estimator_state_round_trip(t_s: float, slip: float, seq: int, reason: str) -> None:
    values = {f.name: 0 for f in tm.PACKETS["estimator_state"].fields}
    values.update(slip=slip, reason=reason, travel_m=0.25)
    pkt = tm.decode_packet(tm.encode_packet("estimator_state", t_s, values, seq))
    assert pkt.t_s == pytest.approx(t_s, abs=1e-6) and pkt.seq_count == seq
    assert pkt["reason"] == reason and pkt["travel_m"] == 0.25
    assert (math.isnan(slip) and math.isnan(pkt["slip"])) or pkt["slip"] == slip


def test_arrays_round_trip() -> None:
    heights = tuple(range(-128, 128))
    values = {"phase": 2, "tile_ix": -3, "tile_iy": 4, "cell_m": 0.01, "heights_mm": heights}
    assert tm.decode_packet(tm.encode_packet("reconstruction_tile", 3.0, values))["heights_mm"] == heights


@pytest.mark.parametrize(("data", "reason"), [
    (b"", "truncated"), (b"\x09\x02\xc0", "truncated"),
    (ccsds_header(False, 0x7AA, 0, 9) + bytes(10), "unknown_apid"),
    (ccsds_header(False, 0x102, 0, 28) + bytes(10), "truncated"),
    (ccsds_header(False, 0x102, 0, 30) + bytes(30), "bad_length"),
    (ccsds_header(False, 0x102, 0, 28) + bytes(29), "bad_length"),
    (bytes([0x01, 0x02]) + ccsds_header(False, 0x102, 0, 28)[2:] + bytes(28), "malformed"),
    (bytes([0x29]) + ccsds_header(False, 0x102, 0, 28)[1:] + bytes(28), "malformed"),
    (ccsds_header(True, 0x102, 0, 28) + bytes(28), "malformed"),
])
def test_bad_input_raises_packet_error_with_bytes(data: bytes, reason: str) -> None:
    with pytest.raises(PacketError) as err:
        tm.decode_packet(data)
    assert err.value.reason == reason and err.value.raw == data


def test_bad_text_raises() -> None:
    raw = bytearray(tm.encode_packet("scenario_progress", 0.0, {"scenario": "x", "state": 1, "elapsed_s": 0,
                                                                 "duration_s": 1}))
    raw[14] = 0xFF
    with pytest.raises(PacketError, match="ASCII"):
        tm.decode_packet(bytes(raw))


@pytest.mark.parametrize(("change", "match"), [
    ({"level": 256}, "alarm_event"), ({"value": "x"}, "alarm_event"), ({"extra": 1}, "unknown fields"),
    ({"level": 1.5}, "integer"),
])
def test_encode_refuses_bad_values(change: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        tm.encode_packet("alarm_event", 0.0, {**ALARM, **change})


def test_encode_refuses_unknown_kind_and_bad_time() -> None:
    with pytest.raises(ConfigError, match="allowed estimator_state"):
        tm.encode_packet("nope", 0.0, {})
    with pytest.raises(ConfigError, match="finite"):
        tm.encode_packet("alarm_event", math.nan, ALARM)
    with pytest.raises(ConfigError, match="at most 32"):
        tm.encode_packet("scenario_verdict", 0.0, {"scenario": "x" * 33, "passed": 1, "criteria": 1,
                                                   "failed": 0})


def test_datagram_with_two_packets_and_damage() -> None:
    a = tm.encode_packet("alarm_event", 1.0, ALARM)
    assert [p.t_s for p in tm.decode_datagram(a + a)] == [1.0, 1.0]
    with pytest.raises(PacketError):
        tm.decode_datagram(a + a[:10])


def test_table_is_consistent() -> None:
    assert len(tm.BY_APID) == len(tm.PACKETS)
    assert {"sim_truth", "scenario_progress", "scenario_verdict", "scenario_criterion"} == tm.BENCH_ONLY
    assert all(0x180 <= tm.PACKETS[n].apid < 0x1C0 for n in tm.BENCH_ONLY)


def test_docs_match_the_definitions() -> None:
    doc = Path(__file__).resolve().parents[3] / "docs" / "telemetry.md"
    assert doc.read_text(encoding="utf-8") == markdown(), "regenerate docs/telemetry.md (see its header)"


def test_docs_give_every_field_offset() -> None:
    text = markdown()
    for d in tm.PACKETS.values():
        assert f"apid 0x{d.apid:03X}" in text
        for f in d.fields:
            assert f"`{f.name}`" in text


def test_cosmos_definition_matches_the_table_bit_for_bit() -> None:
    from estimator.protocols.telemetry.cosmos import cmd_tlm

    text = cmd_tlm()
    doc = Path(__file__).resolve().parents[3] / "docs" / "cosmos" / "rover_cmd_tlm.txt"
    assert doc.read_text(encoding="utf-8") == text, "regenerate docs/cosmos/rover_cmd_tlm.txt"
    bits: dict[str, int] = {}
    current = ""
    for line in text.splitlines():
        words = line.split()
        if words and words[0] in ("TELEMETRY", "COMMAND"):
            current = words[2].lower()
            bits[current] = 0
        elif words and words[0] == "APPEND_ARRAY_ITEM":
            bits[current] += int(words[4])
        elif words and words[0].startswith("APPEND_"):
            bits[current] += int(words[2])
    assert bits == {name: d.packet_bytes * 8 for name, d in tm.PACKETS.items()}
