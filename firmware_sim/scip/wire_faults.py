"""Byte-level damage to one encoded scan reply: a bit flipped in a data character, a reply cut short.

Both act on the data lines only (after the echo, status and timestamp lines), and leave every LF
where it was: the host's framing still finds its lines, and only the data's checksum tells.
"""

from __future__ import annotations

LF = 0x0A
DATA_MIN, DATA_MAX = 0x30, 0x6F
"""The SCIP data alphabet: 6 bits plus 0x30."""
HEADER_LINES = 3
"""Echo, status and timestamp come before the data lines."""


def data_positions(reply: bytes) -> list[int]:
    """Indices of the data lines' payload characters (no checksum character, no LF) of a scan reply."""
    out: list[int] = []
    start = 0
    for number, line in enumerate(reply.split(b"\n")):
        if number >= HEADER_LINES and len(line) >= 2:
            out.extend(range(start, start + len(line) - 1))
        start += len(line) + 1
    return out


def _pick(items: list[int], u: float) -> int:
    return items[min(int(u * len(items)), len(items) - 1)]


def flip_data_bit(reply: bytes, u_char: float, u_bit: float) -> bytes:
    """The reply with one bit of one data character flipped (chosen by two uniform draws in [0, 1)).

    The bit is one of the six low bits whose flip keeps the character in the data alphabet, so the
    line's checksum fails (a flip of bit k changes the byte sum by 2**k, k < 6) and nothing else does.
    """
    positions = data_positions(reply)
    if not positions:
        return reply
    i = _pick(positions, u_char)
    char = reply[i]
    bits = [b for b in range(6) if DATA_MIN <= char ^ (1 << b) <= DATA_MAX]
    buf = bytearray(reply)
    buf[i] = char ^ (1 << _pick(bits, u_bit))
    return bytes(buf)


def truncate_in_data(reply: bytes, u_cut: float) -> bytes:
    """The reply cut just after one of its data characters (chosen by a uniform draw in [0, 1)).

    What is left ends inside a data line: no checksum character or LF of that line, no closing LF LF.
    """
    positions = data_positions(reply)
    if not positions:
        return reply
    return reply[: _pick(positions, u_cut) + 1]
