"""The uplink: authenticated commands (HMAC-SHA256 with a sequence number) sent to the rover over UDP.

The key comes from a file or an environment variable (hex text, as the onboard reads it), never
from the source. Sequence numbers start at the wall-clock second the tool started and go up by one
per command, so a restarted tool never reuses a number the rover has already accepted (the rover
refuses any number not above the last one it accepted).
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

from estimator.errors import ConfigError
from estimator.protocols.endpoints import parse_endpoint
from estimator.protocols.telemetry import encode_command, parse_key

DEFAULT_ROVER = "127.0.0.1:10951"
"""The onboard program's default command port."""
KEY_ENV = "ROVER_COMMAND_KEY"
"""The environment variable the key is read from when no key file is given."""


def load_key(key_file: str | None = None, key_env: str = KEY_ENV) -> bytes | None:
    """The key from key_file, else from the variable key_env, else None (commands disabled)."""
    if key_file:
        try:
            return parse_key(Path(key_file).read_text(encoding="ascii"))
        except OSError as exc:
            raise ConfigError(f"command key file {key_file}: cannot be read ({exc.strerror or exc})") from exc
    text = os.environ.get(key_env, "")
    return parse_key(text) if text.strip() else None


class Uplink:
    """Sends tagged commands from one socket; records each one sent."""

    def __init__(self, key: bytes | None, rover: str = DEFAULT_ROVER, first_seq: int | None = None) -> None:
        self.key = key
        self.rover = parse_endpoint(rover, "rover command address")
        self.next_seq = int(time.time()) if first_seq is None else int(first_seq)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sent: list[tuple[str, int, dict[str, int]]] = []
        self.sent_packets: list[bytes] = []

    @property
    def enabled(self) -> bool:
        """True when a key was given."""
        return self.key is not None

    def send(self, name: str, **values: int) -> tuple[int, bytes]:
        """Encode, tag and send one command; returns (cmd_seq, the packet). ConfigError without a key."""
        if self.key is None:
            raise ConfigError(f"command {name}: no command key (give --key-file or set {KEY_ENV})")
        seq = self.next_seq
        packet = encode_command(name, seq, self.key, values)
        self.next_seq += 1
        self.sock.sendto(packet, self.rover)
        self.sent.append((name, seq, dict(values)))
        self.sent_packets.append(packet)
        return seq, packet

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
