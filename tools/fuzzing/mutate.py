"""Seeded mutation of valid inputs: bit flips, interesting bytes, inserts, deletions, truncation, repeats,
splices and concatenations of seeds, tokens of the format, and numbers swapped for extreme ones.

Everything is drawn from one ``random.Random``: the tool passes a seeded one, the property tests the one
hypothesis controls (``st.randoms``), so both explore the same mutations and a failure replays exactly.
"""

from __future__ import annotations

import random
import re
from collections.abc import Callable, Sequence

INTERESTING = (0x00, 0x01, 0x07, 0x0A, 0x0D, 0x20, 0x22, 0x2C, 0x30, 0x39, 0x3A, 0x3B, 0x3D, 0x5B, 0x5D,
               0x6F, 0x70, 0x7F, 0x80, 0xC0, 0xFE, 0xFF)
"""Bytes that end lines, separate fields, bound character ranges or break UTF-8."""
NUMBERS = (b"0", b"-1", b"1", b"255", b"256", b"65535", b"65536", b"4294967295", b"4294967296",
           b"9223372036854775807", b"9223372036854775808", b"99999999999999999999", b"1e308", b"-1e308",
           b"1e-320", b"nan", b"inf", b"-inf", b"0x7FFFFFFF", b"0.0", b"-0.0", b"1_0", b"99")
"""What a number in a text format is swapped for."""
NESTING = (b"[", b"{a=", b"a.", b"[[", b"\x00")
"""What is repeated to nest a value deep (arrays, inline tables, dotted keys)."""
ANCHORS = (b"= ", b"{", b"\n")
_DIGITS = re.compile(rb"-?[0-9]+(\.[0-9]+)?")

Op = Callable[[random.Random, bytes, Sequence[bytes], Sequence[bytes]], bytes]


def _pos(rng: random.Random, data: bytes, end: bool = False) -> int:
    return rng.randint(0, len(data)) if end or not data else rng.randrange(len(data))


def _span(rng: random.Random, data: bytes) -> tuple[int, int]:
    start = _pos(rng, data, end=True)
    return start, min(len(data), start + rng.choice((1, 2, 4, 8, 16, 64, 256)))


def flip_bit(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """One bit flipped."""
    if not data:
        return data
    i = _pos(rng, data)
    return data[:i] + bytes([data[i] ^ (1 << rng.randrange(8))]) + data[i + 1:]


def set_byte(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """One byte set to an interesting or a random value."""
    if not data:
        return data
    i = _pos(rng, data)
    value = rng.choice(INTERESTING) if rng.random() < 0.6 else rng.randrange(256)
    return data[:i] + bytes([value]) + data[i + 1:]


def insert_bytes(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """A few random bytes inserted."""
    i = _pos(rng, data, end=True)
    return data[:i] + rng.randbytes(rng.randint(1, 8)) + data[i:]


def delete_span(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """A span removed."""
    start, end = _span(rng, data)
    return data[:start] + data[end:]


def truncate(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """Cut short at a random point."""
    return data[:_pos(rng, data, end=True)]


def repeat_span(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """A span repeated up to 64 times in place."""
    start, end = _span(rng, data)
    return data[:end] + data[start:end] * rng.choice((1, 2, 8, 64)) + data[end:]


def splice(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """This input's head on another seed's tail."""
    other = rng.choice(seeds)
    return data[:_pos(rng, data, end=True)] + other[_pos(rng, other, end=True):]


def concatenate(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """Another seed before or after (streams of frames)."""
    other = rng.choice(seeds)
    return data + other if rng.random() < 0.5 else other + data


def insert_token(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """A token of the format (a terminator, a keyword, a quote) inserted or written over."""
    token = rng.choice(tokens) if tokens else bytes([rng.choice(INTERESTING)])
    i = _pos(rng, data, end=True)
    cut = len(token) if rng.random() < 0.5 else 0
    return data[:i] + token + data[i + cut:]


def swap_number(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """A decimal number of a text format replaced by an extreme one."""
    found = list(_DIGITS.finditer(data[:65536]))
    if not found:
        return insert_token(rng, data, seeds, NUMBERS)
    m = rng.choice(found)
    return data[:m.start()] + rng.choice(NUMBERS) + data[m.end():]


def nest(rng: random.Random, data: bytes, seeds: Sequence[bytes], tokens: Sequence[bytes]) -> bytes:
    """An opening token repeated up to 2,000 times after a value's or a table's start (deep nesting)."""
    anchor = rng.choice(ANCHORS)
    found = [m.end() for m in re.finditer(re.escape(anchor), data[:65536])]
    i = rng.choice(found) if found else _pos(rng, data, end=True)
    return data[:i] + rng.choice(NESTING) * rng.choice((16, 256, 2000)) + data[i:]


OPS: tuple[Op, ...] = (flip_bit, set_byte, insert_bytes, delete_span, truncate, repeat_span, splice,
                       concatenate, insert_token, swap_number, nest)


def random_bytes(rng: random.Random, tokens: Sequence[bytes], max_len: int) -> bytes:
    """Noise: uniform bytes, or a run of the format's tokens and interesting bytes."""
    n = rng.choice((0, 1, 2, 8, 32, 128, min(max_len, 1024)))
    if rng.random() < 0.5 or not tokens:
        return rng.randbytes(n)
    parts = [rng.choice(tokens) if rng.random() < 0.5 else bytes([rng.choice(INTERESTING)]) for _ in range(n)]
    return b"".join(parts)[:max_len]


def mutate(rng: random.Random, seeds: Sequence[bytes], tokens: Sequence[bytes] = (),
           max_len: int = 8192) -> bytes:
    """One fuzz input: a seed, unchanged (rarely), mutated by 1..8 operations, or noise (one in ten)."""
    if not seeds or rng.random() < 0.1:
        return random_bytes(rng, tokens, max_len)
    data = rng.choice(seeds)
    for _ in range(rng.choice((0, 1, 1, 2, 2, 3, 4, 8))):
        data = rng.choice(OPS)(rng, data, seeds, tokens)[:max_len]
    return data
