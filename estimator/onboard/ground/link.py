"""The onboard end of the telemetry link: UDP downlink of CCSDS packets and the authenticated command port.

Packets are built with estimator.protocols.telemetry (the interface document). The downlink never
blocks the main loop: a send that fails is counted (``send_errors``) and the loop goes on. The
command port (ground/uplink.py) binds the configured host (loopback by default); the downlink's own
socket binds loopback when every destination is on loopback.
"""

from __future__ import annotations

import json
import logging
import socket
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from estimator.onboard.config import TelemetryConfig
from estimator.onboard.ground.uplink import Uplink, is_loopback, load_key, reply_values
from estimator.protocols.endpoints import format_endpoint, parse_endpoint
from estimator.protocols.telemetry import SequenceCounter, encode_packet
from estimator.protocols.telemetry.gate import signing_secret

log = logging.getLogger("rover-onboard.link")
ENDPOINTS_FILE = "endpoints.json"
"""Written in the output folder at start: the command port actually bound."""
__all__ = ["ENDPOINTS_FILE", "Downlink", "Uplink", "load_key", "reply_values", "write_endpoints"]


class Downlink:
    """Sends telemetry packets to every destination; counts packets sent and send errors."""

    def __init__(self, cfg: TelemetryConfig, key: Any = None) -> None:
        self.key = signing_secret(key)
        """Every packet ends with its telemetry tag made with this key (the ring's signing key; None: no
        command key configured, no tag)."""
        self.destinations = [parse_endpoint(d) for d in cfg.send_to]
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if all(is_loopback(host) for host, _ in self.destinations):  # else the system picks the interface
            self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.seq = SequenceCounter()
        self.sent = 0
        self.send_errors = 0
        self.by_kind: dict[str, int] = {}

    def send(self, name: str, t_s: float, values: Mapping[str, Any]) -> bytes:
        """Encode and send one packet at device time ``t_s``; returns its bytes."""
        try:
            raw = encode_packet(name, t_s, values, self.seq.next(name), self.key)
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


def write_endpoints(out_dir: Path, uplink: Uplink | None, cfg: TelemetryConfig) -> Path:
    """OUT/endpoints.json: where commands go and where telemetry is sent."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    path = Path(out_dir) / ENDPOINTS_FILE
    command = format_endpoint(*uplink.address[:2]) if uplink is not None else None
    path.write_text(json.dumps({"command": command, "telemetry": list(cfg.send_to)}) + "\n", encoding="utf-8")
    return path
