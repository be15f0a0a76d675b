"""Command keys: the key file's format, its checks (as ssh checks a private key) and the key ring.

A key file (or the variable named instead) holds one key as hex digits, which is key id 0, or one
key per line as ``ID:HEX`` (ID a decimal 0..65535), so keys can be rotated: the onboard accepts a
command tagged with any key of its ring (the packet names the key id), the ground signs with the
highest id. Blank lines and lines starting with ``#`` are ignored. Refused, naming the file, what
was found and what is allowed: a file that group or others may read or write (mode & 0o077), one
that is not a regular file or is over 64 KiB, text that is not ASCII, a key under 16 bytes, a key of
one byte repeated (all zero), two keys with one id. ``load_key`` is the one loader of every program.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from estimator.errors import ConfigError

KEY_BYTES_MIN = 16
"""Shortest key accepted (bytes); the HIL runner writes 32."""
KEY_ID_MAX = 0xFFFF
"""Largest key id (the command's secondary header carries it as uint16)."""
KEY_FILE_BYTES_MAX = 65536
"""Largest key file read."""
KEYS_MAX = 16
"""Most keys in one ring."""
ALLOWED_MODE = "0600 or 0400 (owner only)"


@dataclass(frozen=True, repr=False)
class CommandKey:
    """One key of a ring: its id (in every command it tags) and its secret bytes (never printed)."""

    key_id: int
    secret: bytes

    def __repr__(self) -> str:
        return f"CommandKey(key_id={self.key_id}, {len(self.secret)} bytes)"


@dataclass(frozen=True)
class KeyRing:
    """The keys of one key file or variable, by id; ``source`` names where they came from."""

    keys: tuple[CommandKey, ...]
    source: str = "command key"

    def get(self, key_id: int) -> CommandKey | None:
        """The key with this id, or None."""
        return next((k for k in self.keys if k.key_id == key_id), None)

    @property
    def signing(self) -> CommandKey:
        """The key a ground tool signs with: the highest id."""
        return max(self.keys, key=lambda k: k.key_id)

    @property
    def ids(self) -> tuple[int, ...]:
        """The key ids, ascending."""
        return tuple(sorted(k.key_id for k in self.keys))


def check_secret(secret: bytes, where: str) -> bytes:
    """The secret if it is long enough and not one byte repeated; ConfigError naming ``where`` otherwise."""
    if len(secret) < KEY_BYTES_MIN:
        raise ConfigError(f"{where}: {len(secret)} bytes, allowed at least {KEY_BYTES_MIN} "
                          f"({2 * KEY_BYTES_MIN} hex digits) of random bytes")
    if len(set(secret)) == 1:
        raise ConfigError(f"{where}: every byte is 0x{secret[0]:02x}, allowed random bytes "
                          "(e.g. python -c 'import os; print(os.urandom(32).hex())')")
    return secret


def _hex(digits: str, where: str) -> bytes:
    try:
        return bytes.fromhex(digits)
    except ValueError:
        raise ConfigError(f"{where}: allowed hex digits only (an even number of them)") from None


def read_keys(text: str | bytes, source: str = "command key") -> KeyRing:
    """The key ring in a key file's or variable's text (the module's doc); ConfigError naming ``source``."""
    if isinstance(text, bytes):
        try:
            text = text.decode("ascii")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{source}: not ASCII text (byte 0x{text[exc.start]:02x} at offset "
                              f"{exc.start}); allowed hex digits, or ID:HEX lines") from None
    if not text.isascii():
        raise ConfigError(f"{source}: not ASCII text; allowed hex digits, or ID:HEX lines")
    lines = [ln.strip() for ln in text.splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    if not lines:
        raise ConfigError(f"{source}: empty; allowed hex digits, or ID:HEX lines")
    if not any(":" in ln for ln in lines):       # the plain format: one key, id 0, whitespace ignored
        return KeyRing((CommandKey(0, check_secret(_hex("".join("".join(lines).split()), source), source)),),
                       source)
    keys: list[CommandKey] = []
    for n, line in enumerate(lines, 1):
        ident, sep, digits = line.partition(":")
        where = f"{source}: key line {n}"
        if not (sep and ident.strip().isdigit() and int(ident) <= KEY_ID_MAX):
            raise ConfigError(f"{where}: allowed ID:HEX with ID a decimal 0..{KEY_ID_MAX}")
        key_id = int(ident)
        if any(k.key_id == key_id for k in keys):
            raise ConfigError(f"{where}: key id {key_id} given twice; allowed one key per id")
        keys.append(CommandKey(key_id, check_secret(_hex("".join(digits.split()), f"{where} (id {key_id})"),
                                                    f"{where} (id {key_id})")))
    if len(keys) > KEYS_MAX:
        raise ConfigError(f"{source}: {len(keys)} keys, allowed at most {KEYS_MAX}")
    return KeyRing(tuple(keys), source)


def load_key_file(path: str | Path) -> KeyRing:
    """The key ring of a key file after its checks (owner-only mode, a regular file, <= 64 KiB, ASCII)."""
    where = f"command key file {path}"
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise ConfigError(f"{where}: cannot be read ({exc.strerror or exc})") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise ConfigError(f"{where}: not a regular file; allowed a file of mode {ALLOWED_MODE}")
    with os.fdopen(fd, "rb") as f:
        mode = stat.S_IMODE(st.st_mode)
        if mode & 0o077:
            raise ConfigError(f"{where}: mode {mode:04o} lets group or others read or write the key; allowed "
                              f"{ALLOWED_MODE}: chmod 600 {path}")
        if st.st_size > KEY_FILE_BYTES_MAX:
            raise ConfigError(f"{where}: {st.st_size} bytes, allowed at most {KEY_FILE_BYTES_MAX}")
        try:
            data = f.read(KEY_FILE_BYTES_MAX + 1)
        except OSError as exc:
            raise ConfigError(f"{where}: cannot be read ({exc.strerror or exc})") from None
    return read_keys(data, where)


def load_key(key_file: str | Path | None = None, key_env: str = "",
             environ: Mapping[str, str] | None = None, *, env_required: bool = False) -> KeyRing | None:
    """The key ring from ``key_file``, else from the variable ``key_env``, else None (no commands).

    ``env_required``: a variable named but not set is a ConfigError (the onboard's key_env), not None."""
    if key_file:
        return load_key_file(key_file)
    if not key_env:
        return None
    env = os.environ if environ is None else environ
    if key_env not in env or not env[key_env].strip():
        if env_required:
            raise ConfigError(f"command key variable {key_env}: no such environment variable (or empty)")
        return None
    return read_keys(env[key_env], f"command key variable {key_env}")
