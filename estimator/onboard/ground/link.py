"""The onboard end of the telemetry link: UDP downlink of CCSDS packets and the authenticated command port.

Packets are built with estimator.protocols.telemetry (the interface document). The downlink never
blocks the main loop: a send that fails is counted (``send_errors``) and the loop goes on. The
command port binds the configured host (loopback by default) and is read without blocking once per
pass; every command is answered with a ``command_reply`` packet.
"""

from __future__ import annotations

import json
import logging
import os
import socket
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError, PacketError, PortError
from estimator.onboard.config import TelemetryConfig
from estimator.protocols.endpoints import format_endpoint, parse_endpoint
from estimator.protocols.telemetry import (
    REJECT_REASONS,
    Command,
    CommandGate,
    SequenceCounter,
    encode_packet,
    parse_key,
    peek_command,
)

log = logging.getLogger("rover-onboard.link")
ENDPOINTS_FILE = "endpoints.json"
"""Written in the output folder at start: the command port actually bound."""
MAX_COMMANDS_PER_PASS = 16


def load_key(cfg: TelemetryConfig, environ: Mapping[str, str] | None = None) -> bytes | None:
    """The command key from the configured file or environment variable (None: uplink off)."""
    env = os.environ if environ is None else environ
    if cfg.key_file:
        try:
            return parse_key(Path(cfg.key_file).read_text(encoding="ascii"))
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"telemetry.key_file={cfg.key_file!r}: cannot read the key: {exc}") from exc
    if cfg.key_env:
        if cfg.key_env not in env:
            raise ConfigError(f"telemetry.key_env={cfg.key_env!r}: no such environment variable")
        return parse_key(env[cfg.key_env])
    return None


class Downlink:
    """Sends telemetry packets to every destination; counts packets sent and send errors."""

    def __init__(self, cfg: TelemetryConfig) -> None:
        self.destinations = [parse_endpoint(d) for d in cfg.send_to]
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.seq = SequenceCounter()
        self.sent = 0
        self.send_errors = 0
        self.by_kind: dict[str, int] = {}

    def send(self, name: str, t_s: float, values: Mapping[str, Any]) -> bytes:
        """Encode and send one packet at device time ``t_s``; returns its bytes."""
        try:
            raw = encode_packet(name, t_s, values, self.seq.next(name))
        except ConfigError as exc:  # a value the packet cannot carry never stops the rover
            self.send_errors += 1
            log.warning("telemetry %s not sent: %s", name, exc)
            return b""
        for dest in self.destinations:
            try:
                self.sock.sendto(raw, dest)
            except OSError as exc:
                self.send_errors += 1
                log.debug("telemetry send to %s failed: %s", dest, exc)
        self.sent += 1
        self.by_kind[name] = self.by_kind.get(name, 0) + 1
        return raw

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


class Uplink:
    """The command port: authenticated commands in (CommandGate), rejections counted by reason."""

    def __init__(self, cfg: TelemetryConfig, key: bytes) -> None:
        self.gate = CommandGate(key)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((cfg.command_host, cfg.command_port))
        except OSError as exc:
            self.sock.close()
            raise PortError(f"telemetry: cannot bind the command port {cfg.command_host}:"
                            f"{cfg.command_port}: {exc}") from exc
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        self.rejected: list[dict[str, Any]] = []

    def receive(self) -> list[tuple[bytes, Command | PacketError]]:
        """Commands waiting on the port, each checked: the command, or the error that refused it."""
        out: list[tuple[bytes, Command | PacketError]] = []
        for _ in range(MAX_COMMANDS_PER_PASS):
            try:
                data, _ = self.sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                log.warning("command port: %s", exc)
                break
            try:
                out.append((data, self.gate.check(data)))
            except PacketError as exc:
                apid, seq = peek_command(data)
                self.rejected.append({"reason": exc.reason, "apid": apid, "cmd_seq": seq, "detail": str(exc)})
                log.warning("command refused (%s): %s", exc.reason, exc)
                out.append((data, exc))
        return out

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


def reply_values(data: bytes, outcome: Command | PacketError, rejected_total: int,
                 refusal: str = "") -> dict[str, Any]:
    """Field values of the command_reply packet answering one command (``refusal``: an execution refusal)."""
    apid, seq = peek_command(data)
    if isinstance(outcome, PacketError):
        reason, detail = outcome.reason, str(outcome)
    elif refusal:
        reason, detail = "not_applicable", refusal
    else:
        reason, detail = "none", ""
    code = {v: k for k, v in REJECT_REASONS.items()}.get(reason, 3)
    return {"command_apid": apid, "cmd_seq": seq, "accepted": int(reason == "none"), "reason": code,
            "rejected_total": rejected_total,
            "detail": detail.encode("ascii", "replace")[:32].decode("ascii")}


def write_endpoints(out_dir: Path, uplink: Uplink | None, cfg: TelemetryConfig) -> Path:
    """OUT/endpoints.json: where commands go and where telemetry is sent."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    path = Path(out_dir) / ENDPOINTS_FILE
    command = format_endpoint(*uplink.address[:2]) if uplink is not None else None
    path.write_text(json.dumps({"command": command, "telemetry": list(cfg.send_to)}) + "\n", encoding="utf-8")
    return path
