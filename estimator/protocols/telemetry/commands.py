"""Commands (TC packets) <-> bytes, authenticated with HMAC-SHA256 over the packet and its sequence number.

A command packet is a CCSDS TC space packet whose secondary header holds ``cmd_seq`` (uint32), the
``key_id`` (uint16) of the key that tagged it and 2 zero bytes, followed by the kind's fields and a
32-byte HMAC-SHA256 tag over every byte before it. ``CommandGate`` is the receiving side: it accepts
a command only with a known key id, a valid tag and a sequence number above the last one accepted
with that key and at most ``SEQUENCE_WINDOW`` ahead of it (a replay, an old command or a jump is
refused). Keys come from estimator.protocols.telemetry.keys; this module does no I/O (the gate's
``commit`` hook persists a window before the command takes effect).
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from spacepackets.ccsds.spacepacket import SpacePacket

from estimator.errors import ConfigError, PacketError
from estimator.protocols.telemetry.codec import definition, header, pack_fields, read_header, unpack_fields
from estimator.protocols.telemetry.definitions import PRIMARY_HEADER_BYTES, SECONDARY_HEADER_BYTES, TAG_BYTES
from estimator.protocols.telemetry.keys import KEY_BYTES_MIN, KEY_ID_MAX, CommandKey, KeyRing, read_keys

_SEQ = struct.Struct(">IH")
MAX_CMD_SEQ = 0xFFFF_FFFF
SEQUENCE_WINDOW = 1 << 16
"""A command's sequence number may be at most this far above the last one accepted with its key (and, on
a fresh window, at most MAX_CMD_SEQ - SEQUENCE_WINDOW): one tagged jump cannot lock out the ground."""
AnyKey = bytes | CommandKey | KeyRing
"""What the codec takes as a key: bytes (key id 0), one CommandKey or a KeyRing."""


@dataclass(frozen=True)
class Command:
    """A decoded, authenticated command: kind, sequence number, field values, id of the key that tagged it."""

    name: str
    cmd_seq: int
    values: Mapping[str, Any] = field(default_factory=dict)
    apid: int = 0
    key_id: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "apid", definition(self.name, "tc").apid)
        object.__setattr__(self, "values", MappingProxyType(dict(self.values)))

    def __getitem__(self, name: str) -> Any:
        return self.values[name]


def parse_key(text: str | bytes) -> bytes:
    """The signing key's secret from a key file's or variable's text (keys.read_keys: its checks)."""
    return read_keys(text).signing.secret


def as_ring(key: AnyKey) -> KeyRing:
    """A key ring of any key the codec takes; ConfigError for a short or repeated-byte secret."""
    if isinstance(key, KeyRing):
        return key
    if isinstance(key, CommandKey):
        return KeyRing((key,))
    if not isinstance(key, bytes) or len(key) < KEY_BYTES_MIN:
        raise ConfigError(f"command key: allowed bytes of length >= {KEY_BYTES_MIN}")
    return KeyRing((CommandKey(0, key),))


def tag(key: bytes, body: bytes) -> bytes:
    """HMAC-SHA256 of a command packet's bytes before the tag."""
    return hmac.new(key, body, hashlib.sha256).digest()


def encode_command(name: str, cmd_seq: int, key: AnyKey, values: Mapping[str, Any] | None = None,
                   seq_count: int | None = None, key_id: int | None = None) -> bytes:
    """A command packet of kind ``name`` with sequence number ``cmd_seq``, tagged with ``key`` (bytes: key
    id 0, or ``key_id``; a KeyRing: its signing key) and naming that key's id."""
    d = definition(name, "tc")
    if not isinstance(cmd_seq, int) or not 0 <= cmd_seq <= MAX_CMD_SEQ:
        raise ConfigError(f"{name}: cmd_seq={cmd_seq!r}: allowed 0..{MAX_CMD_SEQ}")
    if isinstance(key, bytes):
        secret, ident = key, 0 if key_id is None else key_id
    else:
        one = key.signing if isinstance(key, KeyRing) else key
        secret, ident = one.secret, one.key_id
    if not 0 <= ident <= KEY_ID_MAX:
        raise ConfigError(f"{name}: key_id={ident!r}: allowed 0..{KEY_ID_MAX}")
    user = pack_fields(d, values or {})
    sec = _SEQ.pack(cmd_seq, ident) + bytes(SECONDARY_HEADER_BYTES - _SEQ.size)
    hdr = header(d, cmd_seq % 16384 if seq_count is None else seq_count, len(sec) + len(user) + TAG_BYTES)
    body = bytes(SpacePacket(hdr, sec, user).pack())
    return body + tag(secret, body)


def peek_command(data: bytes) -> tuple[int, int]:
    """(apid, cmd_seq) of a command packet without checking its tag; (0, 0) if unreadable."""
    raw = bytes(data)
    if len(raw) < PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES:
        return 0, 0
    apid = ((raw[0] & 0x07) << 8) | raw[1]
    seq, _ = _SEQ.unpack_from(raw, PRIMARY_HEADER_BYTES)
    return apid, seq


def peek_key_id(data: bytes) -> int:
    """The key id a command packet names, without checking its tag; 0 if unreadable."""
    raw = bytes(data)
    if len(raw) < PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES:
        return 0
    return int(_SEQ.unpack_from(raw, PRIMARY_HEADER_BYTES)[1])


def decode_command(data: bytes, key: AnyKey) -> Command:
    """The command in ``data`` after checking its layout, key id and tag; PacketError (reason) if refused."""
    raw = bytes(data)
    ring = as_ring(key)
    _, d = read_header(raw)
    if d.kind != "tc":
        raise PacketError(f"{d.name} is telemetry, not a command", raw, "malformed")
    if len(raw) != d.packet_bytes:
        raise PacketError(f"{d.name}: {len(raw)} bytes, the kind has {d.packet_bytes}", raw, "bad_length")
    cmd_seq, key_id = _SEQ.unpack_from(raw, PRIMARY_HEADER_BYTES)
    one = ring.get(key_id)
    if one is None:
        raise PacketError(f"{d.name}: key id {key_id} is not in the key ring (ids {list(ring.ids)})", raw,
                          "unknown_key")
    body, got = raw[:-TAG_BYTES], raw[-TAG_BYTES:]
    if not hmac.compare_digest(got, tag(one.secret, body)):
        raise PacketError(f"{d.name}: HMAC-SHA256 tag does not match (wrong key or altered packet)", raw,
                          "bad_tag")
    if raw[PRIMARY_HEADER_BYTES + _SEQ.size:PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES].strip(b"\0"):
        raise PacketError(f"{d.name}: secondary header spare bytes not zero", raw, "malformed")
    values = unpack_fields(d, body[PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES:], raw)
    return Command(d.name, cmd_seq, values, key_id=key_id)


class CommandGate:
    """The onboard's door for commands: a known key id, a valid tag and a sequence number in the window.

    ``windows``: the last sequence number accepted per key id (a persisted window, read back at start).
    ``commit(key_id, cmd_seq)`` is called before a command is accepted (the window saved before the
    command takes effect); if it raises PacketError the command is refused with that reason."""

    def __init__(self, key: AnyKey, windows: Mapping[int, int] | None = None,
                 commit: Callable[[int, int], None] | None = None) -> None:
        self.ring = as_ring(key)
        self.windows: dict[int, int] = dict(windows or {})
        self.commit = commit
        self.accepted = 0
        self.rejected: dict[str, int] = {}

    @property
    def last_seq(self) -> int | None:
        """The last sequence number accepted with the signing key (None: none yet)."""
        return self.windows.get(self.ring.signing.key_id)

    def check(self, data: bytes) -> Command:
        """The command if it may be executed; PacketError (reason bad_tag, old_sequence, ...) otherwise."""
        try:
            cmd = decode_command(data, self.ring)
            self._in_window(cmd, bytes(data))
            if self.commit is not None:
                self.commit(cmd.key_id, cmd.cmd_seq)
        except PacketError as exc:
            self.rejected[exc.reason] = self.rejected.get(exc.reason, 0) + 1
            raise
        self.windows[cmd.key_id] = cmd.cmd_seq
        self.accepted += 1
        return cmd

    def _in_window(self, cmd: Command, raw: bytes) -> None:
        last = self.windows.get(cmd.key_id)
        if last is not None and cmd.cmd_seq <= last:
            raise PacketError(f"{cmd.name}: sequence number {cmd.cmd_seq} is not above the last accepted "
                              f"{last} (replayed or old command)", raw, "old_sequence")
        top = MAX_CMD_SEQ - SEQUENCE_WINDOW if last is None else last + SEQUENCE_WINDOW
        if cmd.cmd_seq > top:
            raise PacketError(f"{cmd.name}: sequence number {cmd.cmd_seq} is beyond the window (allowed up "
                              f"to {top}: the last accepted + {SEQUENCE_WINDOW})", raw,
                              "sequence_out_of_window")

    @property
    def rejected_total(self) -> int:
        """Commands refused so far, every reason."""
        return sum(self.rejected.values())
