"""Telemetry bounds and authentication: what the interface document allows decodes, what it does not is
refused with a reason; a tag made with the command key's telemetry key, checked with it; the gate's replay
window and a restarted sender."""

from __future__ import annotations

import contextlib
import math
import os
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator.errors import ConfigError, PacketError
from estimator.protocols import telemetry as tm
from estimator.protocols.telemetry.codec import telemetry_key
from estimator.protocols.telemetry.commands import tag as command_tag
from estimator.protocols.telemetry.definitions import (
    ANGLE_LIMIT_RAD,
    DEVICE_TIME_LIMIT_S,
    PRIMARY_HEADER_BYTES,
    SECONDARY_HEADER_BYTES,
    TAG_BYTES,
    TILE_INDEX_LIMIT,
)
from estimator.protocols.telemetry.examples import DEFAULTS, pkt

KEY = bytes(range(1, 33))
OTHER = bytes(range(2, 34))


def patched(raw: bytes, name: str, field: str, fmt: str, value: float) -> bytes:
    """A packet with one field's bytes overwritten (what a sender that ignores the document sends)."""
    d = tm.PACKETS[name]
    offset = PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES
    for f in d.fields:
        if f.name == field:
            return raw[:offset] + struct.pack(">" + fmt, value) + raw[offset + struct.calcsize(">" + fmt):]
        offset += f.size
    raise KeyError(field)


def reason_of(raw: bytes, key: bytes | None = None) -> str:
    with pytest.raises(PacketError) as err:
        tm.decode_packet(raw, key)
    return err.value.reason


@pytest.mark.parametrize(("name", "field", "fmt", "value"), [
    ("reconstruction_tile", "tile_ix", "h", -32768),
    ("reconstruction_tile", "tile_iy", "h", TILE_INDEX_LIMIT),
    ("reconstruction_tile", "cell_m", "f", 3e38), ("scan_profile", "n_points", "B", 255),
    ("attitude", "roll_rad", "f", 10.0), ("attitude", "yaw_rad", "f", -math.inf),
    ("attitude", "x_m", "f", 1e30),
])
def test_a_field_outside_the_document_is_refused_out_of_bounds(name, field, fmt, value):
    raw = patched(pkt(name, 1.0), name, field, fmt, value)
    assert reason_of(raw) == "out_of_bounds"
    with pytest.raises(ConfigError, match="outside the document's range"):
        tm.encode_packet(name, 1.0, {**DEFAULTS[name], field: value})


def test_a_time_outside_the_document_is_refused_and_the_ends_are_allowed():
    raw = pkt("attitude", 1.0)
    far = raw[:PRIMARY_HEADER_BYTES] + struct.pack(">q", int(9e12 * 1e6)) + raw[PRIMARY_HEADER_BYTES + 8:]
    assert reason_of(far) == "out_of_bounds"
    with pytest.raises(ConfigError, match="within"):
        tm.encode_packet("attitude", 9e12, DEFAULTS["attitude"])
    for t in (-DEVICE_TIME_LIMIT_S, DEVICE_TIME_LIMIT_S):
        assert tm.decode_packet(pkt("attitude", t)).t_s == t
    edge = {**DEFAULTS["attitude"], "roll_rad": ANGLE_LIMIT_RAD * 0.999, "pitch_rad": math.nan}
    assert math.isnan(tm.decode_packet(tm.encode_packet("attitude", 1.0, edge))["pitch_rad"])
    for ix in (-TILE_INDEX_LIMIT, TILE_INDEX_LIMIT - 1):
        assert tm.decode_packet(pkt("reconstruction_tile", 1.0, tile_ix=ix, tile_iy=ix))["tile_ix"] == ix


def test_a_tagged_packet_decodes_with_and_without_the_key_and_refuses_a_wrong_one():
    raw = tm.encode_packet("alarm_event", 2.0, DEFAULTS["alarm_event"], 3, key=KEY)
    d = tm.PACKETS["alarm_event"]
    assert len(raw) == d.packet_bytes + TAG_BYTES
    assert tm.decode_packet(raw, KEY).tagged and tm.decode_packet(raw).tagged    # without a key: unchecked
    assert tm.decode_packet(raw, (OTHER, KEY))["level"] == 1                     # a ring: any of its keys
    assert reason_of(raw, OTHER) == "bad_tag"
    assert reason_of(pkt("alarm_event", 2.0), KEY) == "no_tag"
    flipped = bytearray(raw)
    flipped[PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES + 2] ^= 0x02              # a STUCK out of a caution
    assert reason_of(bytes(flipped), KEY) == "bad_tag"
    assert reason_of(raw[:-1], KEY) in {"truncated", "bad_length"}
    assert reason_of(raw + b"x", KEY) == "bad_length"


def test_the_telemetry_key_is_not_the_command_key():
    raw = tm.encode_packet("attitude", 1.0, DEFAULTS["attitude"], key=KEY)
    body = raw[:-TAG_BYTES]
    assert raw[-TAG_BYTES:] != command_tag(KEY, body) and telemetry_key(KEY) != KEY
    with pytest.raises(PacketError):                    # a tagged telemetry packet is no command
        tm.decode_command(raw, KEY)


def test_the_gate_refuses_an_old_packet_while_the_sender_talks_and_takes_a_restart_after_quiet():
    gate = tm.TelemetryGate(KEY, quiet_s=2.0)
    def at(t_s, name="attitude"):
        return tm.encode_packet(name, t_s, DEFAULTS[name], key=KEY)
    for i in range(5):
        gate.check(at(100.0 + i), now_s=10.0 + 0.1 * i)
    gate.check(at(95.0), now_s=10.5)                                   # a little out of order: allowed
    with pytest.raises(PacketError) as err:
        gate.check(at(50.0), now_s=10.6)                               # a capture from 54 s before
    assert err.value.reason == "replayed" and gate.rejected == {"replayed": 1}
    gate.check(at(1.0, "scenario_progress"), now_s=10.7)               # the bench's time is its own
    assert gate.check(at(3.0), now_s=20.0).t_s == 3.0                  # silent 9.4 s: a restarted rover
    assert gate.restarts == 1
    with pytest.raises(PacketError, match="no telemetry tag"):
        gate.check(pkt("attitude", 4.0), now_s=20.1)
    assert tm.TelemetryGate(None).check(pkt("attitude", 1.0)).name == "attitude"    # no key: no tag needed


def _allowed_value(f):
    """A strategy for one field value the document allows (NaN and infinities where not bounded)."""
    if f.type.startswith("str"):
        return st.text(alphabet=st.characters(min_codepoint=1, max_codepoint=127), max_size=f.size)
    if f.type.startswith("f"):
        if f.bounds is not None:
            one = st.one_of(st.floats(*f.bounds, width=32), st.just(math.nan))
        else:
            one = st.floats(width=32, allow_nan=True, allow_infinity=True)
    else:
        bits = struct.calcsize(f.code if f.count == 1 else f.code[len(str(f.count)):]) * 8
        lo, hi = (0, 2 ** bits - 1) if f.type.startswith("u") else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
        if f.bounds is not None:
            lo, hi = max(lo, int(f.bounds[0])), min(hi, int(f.bounds[1]))
        one = st.integers(lo, hi)
    return st.lists(one, min_size=f.count, max_size=f.count).map(tuple) if f.count > 1 else one


TM_KINDS = sorted(n for n, d in tm.PACKETS.items() if d.kind == "tm")


@st.composite
def allowed_packets(draw):
    """(kind, device time, values) of any packet the interface document allows."""
    name = draw(st.sampled_from(TM_KINDS))
    values = {f.name: draw(_allowed_value(f)) for f in tm.PACKETS[name].fields}
    t_s = draw(st.floats(-DEVICE_TIME_LIMIT_S, DEVICE_TIME_LIMIT_S))
    return name, t_s, values


@settings(max_examples=300, deadline=None)
@given(allowed_packets(), st.booleans())
def test_every_packet_the_document_allows_encodes_and_decodes(packet, tagged):
    name, t_s, values = packet
    raw = tm.encode_packet(name, t_s, values, key=KEY if tagged else None)
    got = tm.decode_packet(raw, KEY if tagged else None)
    assert got.name == name and got.tagged == tagged


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=0, max_size=700), st.sampled_from(TM_KINDS))
def test_any_bytes_after_a_good_header_give_a_packet_or_a_packet_error(tail, name):
    d = tm.PACKETS[name]
    head = pkt(name, 1.0)[:PRIMARY_HEADER_BYTES]
    for key in (None, KEY):
        with contextlib.suppress(PacketError):
            tm.decode_packet(head + tail[:d.packet_bytes - PRIMARY_HEADER_BYTES + TAG_BYTES], key)


def test_random_keys_never_verify_each_other():
    raw = tm.encode_packet("estimator_state", 1.0, DEFAULTS["estimator_state"], key=os.urandom(32))
    assert reason_of(raw, os.urandom(32)) == "bad_tag"
