"""The uplink: authenticated commands (HMAC-SHA256 with a sequence number and a key id) sent to the rover.

The key comes from a file or an environment variable (estimator.protocols.telemetry.keys: the same
format and checks as the onboard's), never from the source; commands are signed with the ring's
highest key id. The sequence numbers: with a state file (``rover-gse`` live keeps one per key in its
state folder, ``state_file_for``) the tool goes on from the next number it saved, written before each
command leaves, so a restarted tool continues where it stopped and stays inside the rover's window;
without one (or on its first use) it starts at the wall-clock second, above any number an earlier
tool used at one command a second. Every command waits for its ``command_reply``: ``overdue`` resends
one unanswered after ``reply_timeout_s`` (the same bytes: if the first copy got through, the rover
refuses the copy as old and no command runs twice) and reports it unanswered after its last try.
Replies are counted (accepted, refused by reason).
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import json
import logging
import os
import socket
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from estimator.protocols.endpoints import parse_endpoint
from estimator.protocols.telemetry.commands import MAX_CMD_SEQ, as_ring, encode_command
from estimator.protocols.telemetry.definitions import BY_APID, REJECT_REASONS
from estimator.protocols.telemetry.keys import KeyRing
from estimator.protocols.telemetry.keys import load_key as load_key_ring

log = logging.getLogger("rover-gse.uplink")
DEFAULT_ROVER = "127.0.0.1:10951"
"""The onboard program's default command port."""
KEY_ENV = "ROVER_COMMAND_KEY"
"""The environment variable the key is read from when no key file is given."""
REPLY_TIMEOUT_S = 2.0
"""Wall seconds a command waits for its reply before it is sent again."""
TRIES = 3
"""Times a command is sent in all before it is reported unanswered."""


def load_ring(key_file: str | None = None, key_env: str = KEY_ENV) -> KeyRing | None:
    """The key ring from key_file, else from the variable key_env, else None (commands disabled)."""
    return load_key_ring(key_file, key_env)


def load_key(key_file: str | None = None, key_env: str = KEY_ENV) -> bytes | None:
    """The signing key's secret of ``load_ring`` (the telemetry tag's key); None without a key."""
    ring = load_ring(key_file, key_env)
    return None if ring is None else ring.signing.secret


def state_file_for(ring: KeyRing, environ: Mapping[str, str] | None = None) -> Path:
    """Where the live tool keeps its next sequence number for this key: $XDG_STATE_HOME (else
    ~/.local/state)/rover-gse/uplink-<key fingerprint>.json."""
    env = os.environ if environ is None else environ
    base = Path(env.get("XDG_STATE_HOME") or Path.home() / ".local" / "state")
    one = ring.signing
    name = hmac.new(one.secret, b"rover-gse uplink sequence v1", hashlib.sha256).hexdigest()[:16]
    return base / "rover-gse" / f"uplink-{one.key_id}-{name}.json"


def _loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


def warn_if_exposed(endpoint: str, option: str) -> bool:
    """Warn on stderr when a socket the tool binds (``option``'s 'host:port') is not on loopback."""
    host = endpoint.rpartition(":")[0]
    if _loopback(host):
        return False
    print(f"rover-gse: warning: {option} {endpoint} is not a loopback address: other hosts can reach this "
          "socket (only a tagged packet from the rover's host is taken when a key is given)", file=sys.stderr,
          flush=True)
    return True


@dataclass
class Pending:
    """A command sent and not answered yet."""

    name: str
    cmd_seq: int
    packet: bytes
    sent_s: float
    tries: int = 1


class Uplink:
    """Sends tagged commands from one socket; records each one sent and waits for its reply."""

    def __init__(self, key: KeyRing | bytes | None, rover: str = DEFAULT_ROVER, first_seq: int | None = None,
                 state_file: Path | None = None, reply_timeout_s: float = REPLY_TIMEOUT_S,
                 tries: int = TRIES) -> None:
        self.ring = None if key is None else as_ring(key)
        self.key = None if self.ring is None else self.ring.signing.secret
        """The signing key's secret (None: commands disabled)."""
        self.rover = parse_endpoint(rover, "rover command address")
        self.state_file = state_file
        self.next_seq = self._first_seq() if first_seq is None else int(first_seq)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if _loopback(self.rover[0]):                  # the reply-less socket stays off other interfaces
            self.sock.bind(("127.0.0.1", 0))
        self.sent: list[tuple[str, int, dict[str, int]]] = []
        self.sent_packets: list[bytes] = []
        self.reply_timeout_s, self.tries = reply_timeout_s, tries
        self.pending: dict[int, Pending] = {}
        self.unanswered: list[Pending] = []
        self.replies: dict[str, int] = {}
        """Replies received to this tool's commands, by reason ('none': accepted)."""
        self.resent = 0

    @property
    def enabled(self) -> bool:
        """True when a key was given."""
        return self.key is not None

    def _first_seq(self) -> int:
        saved = self._read_state()
        return saved if saved is not None else int(time.time())

    def _read_state(self) -> int | None:
        if self.state_file is None or not self.state_file.exists():
            return None
        try:
            value = json.loads(self.state_file.read_text(encoding="utf-8"))["next_seq"]
            if isinstance(value, int) and 0 <= value <= MAX_CMD_SEQ:
                return value
        except (OSError, ValueError, KeyError, TypeError):
            pass
        log.warning("uplink state %s unreadable: starting from the wall-clock second", self.state_file)
        return None

    def _save_state(self, next_seq: int) -> None:
        if self.state_file is None:
            return
        tmp = self.state_file.with_name(f".{self.state_file.name}.tmp")
        try:
            self.state_file.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(json.dumps({"next_seq": next_seq}) + "\n")
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.state_file)
        except OSError as exc:
            log.warning("uplink state %s not saved (%s): a restart starts from the wall-clock second",
                        self.state_file, exc.strerror or exc)

    def send(self, name: str, **values: int) -> tuple[int, bytes]:
        """Encode, tag and send one command; returns (cmd_seq, the packet). ConfigError without a key."""
        if self.ring is None:
            raise ConfigError(f"command {name}: no command key (give --key-file or set {KEY_ENV})")
        seq = self.next_seq
        packet = encode_command(name, seq, self.ring, values)
        self.next_seq += 1
        self._save_state(self.next_seq)              # before it leaves: a restart never reuses it
        self.sock.sendto(packet, self.rover)
        self.sent.append((name, seq, dict(values)))
        self.sent_packets.append(packet)
        self.pending[seq] = Pending(name, seq, packet, time.monotonic())
        return seq, packet

    def answered(self, values: Mapping[str, Any]) -> bool:
        """A command_reply's field values: counted, and its command no longer pending; False if it is not
        one of this tool's commands (another tool's, or an unreadable datagram's)."""
        item = self.pending.pop(int(values.get("cmd_seq", -1)), None)
        if item is None or BY_APID.get(int(values.get("command_apid", -1))) is None:
            return False
        reason = REJECT_REASONS.get(int(values.get("reason", 3)), "malformed")
        self.replies[reason] = self.replies.get(reason, 0) + 1
        return True

    def overdue(self, now_s: float | None = None) -> list[str]:
        """Resend the commands unanswered after reply_timeout_s; what to report (resent, or unanswered
        after the last try, which is then given up)."""
        now = time.monotonic() if now_s is None else now_s
        notes = []
        for seq, item in list(self.pending.items()):
            if now - item.sent_s < self.reply_timeout_s:
                continue
            if item.tries >= self.tries:
                del self.pending[seq]
                self.unanswered.append(item)
                notes.append(f"{item.name} seq {seq}: NO REPLY from the rover after {item.tries} tries "
                             f"({self.reply_timeout_s:g} s each); not known to have run")
                continue
            try:
                self.sock.sendto(item.packet, self.rover)
            except OSError as exc:
                notes.append(f"{item.name} seq {seq}: resend failed: {exc}")
            item.tries, item.sent_s = item.tries + 1, now
            self.resent += 1
            notes.append(f"{item.name} seq {seq}: no reply in {self.reply_timeout_s:g} s, sent again "
                         f"(try {item.tries} of {self.tries})")
        return notes

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
