"""Telemetry packets (TM) <-> bytes, built from the definitions table; pure, no I/O, no clock."""

from __future__ import annotations

import functools
import hashlib
import hmac
import math
import numbers
import struct
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, SupportsInt, cast

from spacepackets.ccsds.spacepacket import (
    MAX_APID,
    MAX_SEQ_COUNT,
    PacketType,
    SequenceFlags,
    SpacePacket,
    SpacePacketHeader,
)

from estimator.errors import ConfigError, PacketError
from estimator.protocols.telemetry.definitions import (
    BY_APID,
    DEVICE_TIME_LIMIT_S,
    PACKETS,
    PRIMARY_HEADER_BYTES,
    SECONDARY_HEADER_BYTES,
    TAG_BYTES,
    Field,
    PacketDef,
)

_TIME_TM = struct.Struct(">q")
TM_KEY_LABEL = b"telemetry tag v1"
"""The telemetry key is HMAC-SHA256(command key, this label): one key file, two keys that never mix."""


@dataclass(frozen=True)
class Packet:
    """A decoded telemetry packet: kind name, apid, sequence count, device time and field values.

    ``values`` maps each field name of the kind to an int, a float, a str, or (arrays) a tuple.
    ``packet["slip"]`` reads one field; ``bench_only`` tells a ground tool to keep it apart.
    """

    name: str
    t_s: float
    values: Mapping[str, Any]
    seq_count: int = 0
    apid: int = field(default=0)
    tagged: bool = field(default=False, compare=False)
    """The packet carried a telemetry tag (checked only when the decoder was given the key)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "apid", PACKETS[self.name].apid)
        object.__setattr__(self, "values", MappingProxyType(dict(self.values)))

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    @property
    def bench_only(self) -> bool:
        """True for a bench-only kind (simulator truth, scenario progress and verdict)."""
        return PACKETS[self.name].bench_only


def definition(name: str, kind: str = "tm") -> PacketDef:
    """The definition of a kind by name; an unknown name raises ConfigError listing the valid ones."""
    d = PACKETS.get(name)
    if d is None or d.kind != kind:
        valid = ", ".join(n for n, p in PACKETS.items() if p.kind == kind)
        raise ConfigError(f"packet kind {name!r}: allowed {valid}")
    return d


def pack_fields(d: PacketDef, values: Mapping[str, Any]) -> bytes:
    """The user data of a kind from its field values; a missing, extra or bad value raises ConfigError."""
    names = d.field_names()
    missing = [n for n in names if n not in values]
    extra = sorted(set(values) - set(names))
    if missing or extra:
        raise ConfigError(f"{d.name}: missing fields {missing}, unknown fields {extra}; "
                          f"fields: {', '.join(names)}")
    flat: list[Any] = []
    for f in d.fields:
        flat.extend(_field_values(d, f, values[f.name]))
    try:
        return struct.pack(d.struct_format, *flat)
    except struct.error as exc:
        raise ConfigError(f"{d.name}: {exc} (field types: "
                          f"{', '.join(f'{f.name}:{f.type}' for f in d.fields)})") from None


def _field_values(d: PacketDef, f: Field, value: Any) -> list[Any]:
    where = f"{d.name}.{f.name}"
    if f.type.startswith("str"):
        if not isinstance(value, str):
            raise ConfigError(f"{where}={value!r}: allowed a str")
        try:
            raw = value.encode("ascii")
        except UnicodeEncodeError:
            raise ConfigError(f"{where}={value!r}: allowed ASCII text only") from None
        if len(raw) > f.size or b"\0" in raw:
            raise ConfigError(f"{where}={value!r}: allowed at most {f.size} ASCII characters, no NUL")
        return [raw]
    items = list(value) if f.count > 1 else [value]
    if len(items) != f.count:
        raise ConfigError(f"{where}: {len(items)} values, allowed exactly {f.count}")
    out = []
    for v in items:
        if not isinstance(v, numbers.Real):
            raise ConfigError(f"{where}={v!r}: allowed a number ({f.type})")
        if f.type.startswith("f"):
            out.append(float(v))
            continue
        if isinstance(v, float) and not v.is_integer():
            raise ConfigError(f"{where}={v!r}: allowed an integer ({f.type})")
        out.append(int(cast(SupportsInt, v)))  # numbers.Real declares no __int__; every real has one
    bad = _outside(f, out)
    if bad is not None and f.bounds is not None:
        raise ConfigError(f"{where}={bad!r}: outside the document's range {f.bounds[0]:g}..{f.bounds[1]:g}")
    return out


def _outside(f: Field, values: Any) -> Any:
    """The first value of a field outside its documented bounds (NaN passes), else None."""
    if f.bounds is None:
        return None
    lo, hi = f.bounds
    for v in values:
        if not (lo <= v <= hi or (isinstance(v, float) and math.isnan(v))):
            return v
    return None


def check_bounds(d: PacketDef, t_s: float, values: Mapping[str, Any], raw: bytes = b"") -> None:
    """PacketError (reason out_of_bounds) for a device time or a field value outside the document's range."""
    if not abs(t_s) <= DEVICE_TIME_LIMIT_S:
        raise PacketError(f"{d.name}: device time {t_s!r} s outside +-{DEVICE_TIME_LIMIT_S:g} s", raw,
                          "out_of_bounds")
    for f in d.fields:
        if f.bounds is None:
            continue
        value = values[f.name]
        bad = _outside(f, value if f.count > 1 else (value,))
        if bad is not None:
            raise PacketError(f"{d.name}.{f.name}={bad!r}: outside the document's range "
                              f"{f.bounds[0]:g}..{f.bounds[1]:g}", raw, "out_of_bounds")


def unpack_fields(d: PacketDef, data: bytes, raw: bytes) -> dict[str, Any]:
    """Field values of a kind from its user data; a wrong size or a non-ASCII text raises PacketError."""
    if len(data) != d.user_data_bytes:
        raise PacketError(f"{d.name}: user data of {len(data)} bytes, allowed exactly {d.user_data_bytes}",
                          raw, "bad_length")
    flat = iter(struct.unpack(d.struct_format, data))
    out: dict[str, Any] = {}
    for f in d.fields:
        if f.type.startswith("str"):
            text = next(flat).rstrip(b"\0")
            try:
                out[f.name] = text.decode("ascii")
            except UnicodeDecodeError:
                raise PacketError(f"{d.name}.{f.name}: not ASCII text", raw, "malformed") from None
        elif f.count > 1:
            out[f.name] = tuple(next(flat) for _ in range(f.count))
        else:
            out[f.name] = next(flat)
    return out


def header(d: PacketDef, seq_count: int, data_field_bytes: int) -> SpacePacketHeader:
    """The primary header of one packet of a kind (data field: secondary header + user data [+ tag])."""
    if not isinstance(seq_count, int) or not 0 <= seq_count <= MAX_SEQ_COUNT:
        raise ConfigError(f"{d.name}: seq_count={seq_count!r}: allowed 0..{MAX_SEQ_COUNT}")
    ptype = PacketType.TC if d.kind == "tc" else PacketType.TM
    return SpacePacketHeader(packet_type=ptype, apid=d.apid, seq_count=seq_count,
                             data_len=data_field_bytes - 1, sec_header_flag=True,
                             seq_flags=SequenceFlags.UNSEGMENTED)


def device_time_us(t_s: float) -> int:
    """Device time in seconds as the secondary header's integer microseconds (ConfigError if not finite)."""
    if not isinstance(t_s, int | float) or not math.isfinite(t_s) or abs(t_s) > DEVICE_TIME_LIMIT_S:
        raise ConfigError(f"device time t_s={t_s!r}: allowed a finite number of seconds within "
                          f"+-{DEVICE_TIME_LIMIT_S:g}")
    return round(t_s * 1e6)


@functools.lru_cache(maxsize=8)
def telemetry_key(key: bytes) -> bytes:
    """The telemetry tag key derived from the shared command key (HMAC-SHA256 with TM_KEY_LABEL)."""
    return hmac.new(key, TM_KEY_LABEL, hashlib.sha256).digest()


def telemetry_tag(key: bytes, body: bytes) -> bytes:
    """The 32-byte tag of a telemetry packet's bytes before it, with the shared command key ``key``."""
    return hmac.new(telemetry_key(key), body, hashlib.sha256).digest()


def encode_packet(name: str, t_s: float, values: Mapping[str, Any], seq_count: int = 0,
                  key: bytes | None = None) -> bytes:
    """A telemetry packet of kind ``name`` at device time ``t_s`` (seconds) with its field values; with
    ``key`` (the shared command key) it ends with its telemetry tag."""
    d = definition(name, "tm")
    user = pack_fields(d, values)
    sec = _TIME_TM.pack(device_time_us(t_s))
    tag_bytes = 0 if key is None else TAG_BYTES
    body = bytes(SpacePacket(header(d, seq_count, len(sec) + len(user) + tag_bytes), sec, user).pack())
    return body if key is None else body + telemetry_tag(key, body)


def encode(packet: Packet, key: bytes | None = None) -> bytes:
    """``encode_packet`` of a Packet."""
    return encode_packet(packet.name, packet.t_s, packet.values, packet.seq_count, key)


def read_header(data: bytes) -> tuple[SpacePacketHeader, PacketDef]:
    """Primary header and kind of the packet at the start of ``data``; PacketError if it cannot be one."""
    raw = bytes(data)
    if len(raw) < PRIMARY_HEADER_BYTES:
        raise PacketError(f"{len(raw)} bytes, a space packet needs at least {PRIMARY_HEADER_BYTES}", raw,
                          "truncated")
    hdr = SpacePacketHeader.unpack(raw)
    if hdr.ccsds_version != 0 or not hdr.sec_header_flag or hdr.seq_flags != SequenceFlags.UNSEGMENTED:
        raise PacketError(f"header version={hdr.ccsds_version}, secondary header={hdr.sec_header_flag}, "
                          f"sequence flags={hdr.seq_flags!r}: allowed version 0, secondary header set, "
                          "unsegmented", raw, "malformed")
    d = BY_APID.get(hdr.apid)
    if d is None:
        raise PacketError(f"apid 0x{hdr.apid:03X} is no packet kind of this link (max 0x{MAX_APID:03X})",
                          raw, "unknown_apid")
    want = PacketType.TC if d.kind == "tc" else PacketType.TM
    if hdr.packet_type != want:
        raise PacketError(f"apid 0x{hdr.apid:03X} ({d.name}) is a {d.kind.upper()} kind, packet type "
                          f"{hdr.packet_type.name}", raw, "malformed")
    total = hdr.packet_len
    if len(raw) < total:
        raise PacketError(f"{d.name}: {len(raw)} bytes, its length field says {total}", raw, "truncated")
    if total != d.packet_bytes and not (d.kind == "tm" and total == d.packet_bytes + TAG_BYTES):
        raise PacketError(f"{d.name}: length field says {total} bytes, the kind has {d.packet_bytes}", raw,
                          "bad_length")
    return hdr, d


def decode_packet(data: bytes, key: bytes | Sequence[bytes] | None = None) -> Packet:
    """The telemetry packet in ``data`` (exactly one); PacketError (with the bytes and a reason) if bad.

    A value outside the document's bounds is refused (out_of_bounds). With ``key`` (the shared command
    key, or the keys of a ring: any of them) the packet must end with a valid telemetry tag: no_tag,
    bad_tag otherwise; without it a tag is skipped unchecked (``Packet.tagged``)."""
    raw = bytes(data)
    hdr, d = read_header(raw)
    if d.kind != "tm":
        raise PacketError(f"{d.name} is a command, not telemetry", raw, "malformed")
    tagged = len(raw) == d.packet_bytes + TAG_BYTES == hdr.packet_len
    if len(raw) != d.packet_bytes and not tagged:
        raise PacketError(f"{d.name}: {len(raw)} bytes, the kind has {d.packet_bytes}", raw, "bad_length")
    body = raw[:d.packet_bytes]
    if key is not None:
        if not tagged:
            raise PacketError(f"{d.name}: no telemetry tag (a key is configured)", raw, "no_tag")
        keys = (key,) if isinstance(key, bytes) else tuple(key)
        got = raw[d.packet_bytes:]
        if not any(hmac.compare_digest(got, telemetry_tag(k, body)) for k in keys):
            raise PacketError(f"{d.name}: telemetry tag does not match (wrong key or altered packet)", raw,
                              "bad_tag")
    start = PRIMARY_HEADER_BYTES
    (t_us,) = _TIME_TM.unpack_from(raw, start)
    values = unpack_fields(d, body[start + SECONDARY_HEADER_BYTES:], raw)
    check_bounds(d, t_us / 1e6, values, raw)
    return Packet(d.name, t_us / 1e6, values, hdr.seq_count, tagged=tagged)


def split_packets(data: bytes) -> Iterator[bytes]:
    """The packets of a buffer holding several back to back (a datagram or a file); PacketError at damage."""
    raw = bytes(data)
    pos = 0
    while pos < len(raw):
        hdr, _ = read_header(raw[pos:])
        yield raw[pos:pos + hdr.packet_len]
        pos += hdr.packet_len


def decode_datagram(data: bytes, key: bytes | Sequence[bytes] | None = None) -> list[Packet]:
    """Every telemetry packet of one UDP datagram (one or more packets back to back)."""
    return [decode_packet(p, key) for p in split_packets(data)]


class SequenceCounter:
    """Per-apid 14-bit sequence counts for a sender (wrap at 16384)."""

    def __init__(self) -> None:
        self._next: dict[int, int] = {}

    def next(self, name: str) -> int:
        """The next count of kind ``name``."""
        apid = PACKETS[name].apid
        n = self._next.get(apid, 0)
        self._next[apid] = (n + 1) % (MAX_SEQ_COUNT + 1)
        return n
