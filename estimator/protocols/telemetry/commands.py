"""Commands (TC packets) <-> bytes, authenticated with HMAC-SHA256 over the packet and its sequence number.

A command packet is a CCSDS TC space packet whose secondary header holds ``cmd_seq`` (uint32) and 4
zero bytes, followed by the kind's fields and a 32-byte HMAC-SHA256 tag over every byte before it.
``CommandGate`` is the receiving side: it accepts a command only with a valid tag and a sequence
number above every one accepted before (a replay or an old command is refused). Keys are bytes
given by the caller (``parse_key`` reads the key-file text); this module does no I/O.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from spacepackets.ccsds.spacepacket import SpacePacket

from estimator.errors import ConfigError, PacketError
from estimator.protocols.telemetry.codec import definition, header, pack_fields, read_header, unpack_fields
from estimator.protocols.telemetry.definitions import PRIMARY_HEADER_BYTES, SECONDARY_HEADER_BYTES, TAG_BYTES

_SEQ = struct.Struct(">I4x")
MAX_CMD_SEQ = 0xFFFF_FFFF
KEY_BYTES_MIN = 16
"""Shortest key accepted (bytes); the HIL runner writes 32."""


@dataclass(frozen=True)
class Command:
    """A decoded, authenticated command: kind name, sequence number and field values."""

    name: str
    cmd_seq: int
    values: Mapping[str, Any] = field(default_factory=dict)
    apid: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "apid", definition(self.name, "tc").apid)
        object.__setattr__(self, "values", MappingProxyType(dict(self.values)))

    def __getitem__(self, name: str) -> Any:
        return self.values[name]


def parse_key(text: str | bytes) -> bytes:
    """The key from a key file's or variable's text: hex digits (whitespace ignored), >= 16 bytes."""
    if isinstance(text, bytes):
        try:
            text = text.decode("ascii")
        except UnicodeDecodeError:
            raise ConfigError("command key: allowed hex digits only (not ASCII)") from None
    digits = "".join(text.split())
    try:
        key = bytes.fromhex(digits)
    except ValueError:
        raise ConfigError("command key: allowed hex digits only (an even number of them)") from None
    if len(key) < KEY_BYTES_MIN:
        raise ConfigError(f"command key: {len(key)} bytes, allowed at least {KEY_BYTES_MIN} "
                          f"({2 * KEY_BYTES_MIN} hex digits)")
    return key


def tag(key: bytes, body: bytes) -> bytes:
    """HMAC-SHA256 of a command packet's bytes before the tag."""
    return hmac.new(key, body, hashlib.sha256).digest()


def encode_command(name: str, cmd_seq: int, key: bytes, values: Mapping[str, Any] | None = None,
                   seq_count: int | None = None) -> bytes:
    """A command packet of kind ``name`` with sequence number ``cmd_seq``, tagged with ``key``."""
    d = definition(name, "tc")
    if not isinstance(cmd_seq, int) or not 0 <= cmd_seq <= MAX_CMD_SEQ:
        raise ConfigError(f"{name}: cmd_seq={cmd_seq!r}: allowed 0..{MAX_CMD_SEQ}")
    user = pack_fields(d, values or {})
    sec = _SEQ.pack(cmd_seq)
    hdr = header(d, cmd_seq % 16384 if seq_count is None else seq_count, len(sec) + len(user) + TAG_BYTES)
    body = bytes(SpacePacket(hdr, sec, user).pack())
    return body + tag(key, body)


def peek_command(data: bytes) -> tuple[int, int]:
    """(apid, cmd_seq) of a command packet without checking its tag; (0, 0) if unreadable."""
    raw = bytes(data)
    if len(raw) < PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES:
        return 0, 0
    apid = ((raw[0] & 0x07) << 8) | raw[1]
    (seq,) = _SEQ.unpack_from(raw, PRIMARY_HEADER_BYTES)
    return apid, seq


def decode_command(data: bytes, key: bytes) -> Command:
    """The command in ``data`` after checking its layout and tag; PacketError (reason) if refused."""
    raw = bytes(data)
    _, d = read_header(raw)
    if d.kind != "tc":
        raise PacketError(f"{d.name} is telemetry, not a command", raw, "malformed")
    if len(raw) != d.packet_bytes:
        raise PacketError(f"{d.name}: {len(raw)} bytes, the kind has {d.packet_bytes}", raw, "bad_length")
    body, got = raw[:-TAG_BYTES], raw[-TAG_BYTES:]
    if not hmac.compare_digest(got, tag(key, body)):
        raise PacketError(f"{d.name}: HMAC-SHA256 tag does not match (wrong key or altered packet)", raw,
                          "bad_tag")
    (cmd_seq,) = _SEQ.unpack_from(raw, PRIMARY_HEADER_BYTES)
    if raw[PRIMARY_HEADER_BYTES + 4:PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES] != b"\0" * 4:
        raise PacketError(f"{d.name}: secondary header spare bytes not zero", raw, "malformed")
    values = unpack_fields(d, body[PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES:], raw)
    return Command(d.name, cmd_seq, values)


class CommandGate:
    """The onboard's door for commands: valid tag and a sequence number newer than any accepted one."""

    def __init__(self, key: bytes) -> None:
        if not isinstance(key, bytes) or len(key) < KEY_BYTES_MIN:
            raise ConfigError(f"command key: allowed bytes of length >= {KEY_BYTES_MIN}")
        self._key = key
        self.last_seq: int | None = None
        self.accepted = 0
        self.rejected: dict[str, int] = {}

    def check(self, data: bytes) -> Command:
        """The command if it may be executed; PacketError (reason bad_tag, old_sequence, ...) otherwise."""
        try:
            cmd = decode_command(data, self._key)
            if self.last_seq is not None and cmd.cmd_seq <= self.last_seq:
                raise PacketError(f"{cmd.name}: sequence number {cmd.cmd_seq} is not above the last accepted "
                                  f"{self.last_seq} (replayed or old command)", bytes(data), "old_sequence")
        except PacketError as exc:
            self.rejected[exc.reason] = self.rejected.get(exc.reason, 0) + 1
            raise
        self.last_seq = cmd.cmd_seq
        self.accepted += 1
        return cmd

    @property
    def rejected_total(self) -> int:
        """Commands refused so far, every reason."""
        return sum(self.rejected.values())
