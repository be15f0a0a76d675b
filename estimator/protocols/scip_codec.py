"""SCIP 2.0 character codec: checksums, 2/3/4-character values, reply lines and 24-bit timestamps.

Pure functions, bytes in and out (Hokuyo document C-42-03320B; see the project's SCIP notes).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import numpy.typing as npt

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols.scip_status import Status

LF = b"\n"
DATA_LINE_CHARS = 64
"""Encoded characters per data line (before its checksum)."""
TIMESTAMP_BITS = 24
TIMESTAMP_MOD = 1 << TIMESTAMP_BITS
"""The sensor's millisecond counter wraps at 2**24 ms (about 4.66 h)."""
_OFFSET = 0x30
_CHAR_MAX = 0x30 + 0x3F


class ScipChecksumError(ProtocolError):
    """A SCIP line whose checksum character does not match its bytes."""


def checksum(data: bytes) -> int:
    """SCIP checksum byte of ``data``: the low 6 bits of the byte sum plus 0x30."""
    return (sum(data) & 0x3F) + _OFFSET


def with_checksum(data: bytes) -> bytes:
    """``data`` followed by its checksum character."""
    return data + bytes([checksum(data)])


def strip_checksum(line: bytes) -> bytes:
    """Payload of a data/status line whose last character is its checksum; ProtocolError if wrong."""
    if len(line) < 2 or checksum(line[:-1]) != line[-1]:
        raise ScipChecksumError(f"SCIP checksum mismatch in line {line!r}", raw=line)
    return line[:-1]


def encode_int(value: int, n_chars: int) -> bytes:
    """Encode a non-negative integer in ``n_chars`` characters of 6 bits each (2, 3 or 4)."""
    _check_width(n_chars)
    value = int(value)
    if not 0 <= value < 1 << (6 * n_chars):
        raise ConfigError(_too_big(value, n_chars))
    return bytes(((value >> (6 * (n_chars - 1 - i))) & 0x3F) + _OFFSET for i in range(n_chars))


def decode_int(chars: bytes) -> int:
    """Decode one 2/3/4-character SCIP value."""
    _check_chars(chars)
    value = 0
    for c in chars:
        value = (value << 6) | (c - _OFFSET)
    return value


def encode_values(values: Sequence[int] | np.ndarray, n_chars: int) -> bytes:
    """Encode a whole array of values (vectorised) into one string of ``n_chars`` characters each."""
    _check_width(n_chars)
    arr = np.asarray(values, dtype=np.int64).ravel()
    if arr.size and (arr.min() < 0 or arr.max() >= 1 << (6 * n_chars)):
        raise ConfigError(_too_big(arr[(arr < 0) | (arr >= 1 << (6 * n_chars))][0], n_chars))
    shifts = 6 * np.arange(n_chars - 1, -1, -1, dtype=np.int64)
    chars = ((arr[:, None] >> shifts[None, :]) & 0x3F) + _OFFSET
    return chars.astype(np.uint8).tobytes()


def decode_values(data: bytes, n_chars: int) -> npt.NDArray[np.int64]:
    """Decode a string of ``n_chars``-character values (vectorised) into an int64 array."""
    _check_width(n_chars)
    if len(data) % n_chars:
        raise ProtocolError(f"{len(data)} characters are not a multiple of {n_chars}", raw=data)
    _check_chars(data)
    codes = np.frombuffer(data, dtype=np.uint8).astype(np.int64).reshape(-1, n_chars) - _OFFSET
    shifts = 6 * np.arange(n_chars - 1, -1, -1, dtype=np.int64)
    values: npt.NDArray[np.int64] = (codes << shifts[None, :]).sum(axis=1)
    return values


def encode_data_lines(payload: bytes) -> list[bytes]:
    """Cut an encoded string into lines of 64 characters, each followed by its checksum (no LF)."""
    return [with_checksum(payload[i : i + DATA_LINE_CHARS]) for i in range(0, len(payload), DATA_LINE_CHARS)]


def join_data_lines(lines: Iterable[bytes]) -> bytes:
    """Check each data line's checksum and join their payloads into one encoded string."""
    return b"".join(strip_checksum(line) for line in lines)


def encode_status(status: str) -> bytes:
    """Status line of a reply: two characters and their checksum, e.g. ``00`` -> ``b"00P"``."""
    raw = status.encode("ascii")
    if len(raw) != 2:
        raise ConfigError(f"SCIP status {status!r} must have 2 characters")
    return with_checksum(raw)


def encode_kv_line(key: str, value: str) -> bytes:
    """A ``KEY:VALUE;c`` line of VV/PP/II; the checksum covers ``KEY:VALUE`` only."""
    body = f"{key}:{value}".encode("ascii")
    return body + b";" + bytes([checksum(body)])


def decode_kv_line(line: bytes) -> tuple[str, str]:
    """Split a ``KEY:VALUE;c`` line into key and value after checking its checksum."""
    if len(line) < 3 or line[-2:-1] != b";":
        raise ProtocolError(f"SCIP KEY:VALUE line without ';c' {line!r}", raw=line)
    if checksum(line[:-2]) != line[-1]:
        raise ScipChecksumError(f"SCIP checksum mismatch in KEY:VALUE line {line!r}", raw=line)
    key, sep, value = line[:-2].decode("ascii", "replace").partition(":")
    if not sep:
        raise ProtocolError(f"SCIP KEY:VALUE line without ':' {line!r}", raw=line)
    return key, value


def encode_reply(echo: bytes, status: str, lines: Iterable[bytes] = ()) -> bytes:
    """Whole reply: echo, status line, already-checksummed lines, and the final empty line."""
    parts = [echo, encode_status(status), *lines]
    return b"\n".join(parts) + b"\n\n"


def encode_kv_reply(echo: bytes, items: Iterable[tuple[str, str]], status: str = Status.OK) -> bytes:
    """VV/PP/II reply from ``(key, value)`` pairs."""
    return encode_reply(echo, status, [encode_kv_line(k, v) for k, v in items])


def encode_timestamp(t_ms: int) -> bytes:
    """Four-character timestamp of a millisecond count, wrapped to 24 bits."""
    return encode_int(int(t_ms) % TIMESTAMP_MOD, 4)


def decode_timestamp(chars: bytes) -> int:
    """Millisecond count (0 .. 2**24-1) of a four-character timestamp."""
    if len(chars) != 4:
        raise ProtocolError(f"SCIP timestamp must have 4 characters, got {chars!r}", raw=chars)
    return decode_int(chars)


def timestamp_diff_ms(later: int, earlier: int) -> int:
    """Signed difference ``later - earlier`` of two 24-bit timestamps, across one wrap."""
    d = (int(later) - int(earlier)) % TIMESTAMP_MOD
    return d - TIMESTAMP_MOD if d >= TIMESTAMP_MOD // 2 else d


def unwrap_timestamps(t_ms: Sequence[int] | np.ndarray) -> np.ndarray:
    """Undo the 24-bit wraps of a timestamp sequence (int64, first value kept)."""
    arr = np.asarray(t_ms, dtype=np.int64)
    if arr.size == 0:
        return arr.copy()
    steps = np.diff(arr) % TIMESTAMP_MOD
    steps = np.where(steps >= TIMESTAMP_MOD // 2, steps - TIMESTAMP_MOD, steps)
    return np.concatenate(([arr[0]], arr[0] + np.cumsum(steps)))


def _check_width(n_chars: int) -> None:
    if n_chars not in (2, 3, 4):
        raise ConfigError(f"n_chars={n_chars!r}: SCIP values have 2, 3 or 4 characters")


def _check_chars(chars: bytes) -> None:
    if not chars:
        raise ProtocolError("empty SCIP value", raw=chars)
    arr = np.frombuffer(chars, dtype=np.uint8)
    if arr.min() < _OFFSET or arr.max() > _CHAR_MAX:
        raise ProtocolError(f"character outside 0x30..0x6F in SCIP data {chars[:80]!r}", raw=bytes(chars))


def _too_big(value: int, n_chars: int) -> str:
    return f"value {value} does not fit {n_chars} SCIP characters (allowed 0..{(1 << 6 * n_chars) - 1})"
