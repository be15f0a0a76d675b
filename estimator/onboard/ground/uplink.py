"""The onboard's command port: authenticated commands in (CommandGate), the window kept across restarts.

The port binds ``[telemetry] command_host`` (loopback by default; any other address is logged as a
warning naming the exposure). Each pass reads what waits, up to ``MAX_DATAGRAMS_PER_PASS`` datagrams
or ``PASS_BUDGET_S`` of work, whichever comes first, so a flood is drained quickly without starving
the main loop; the socket's receive buffer is enlarged so a burst waits instead of being dropped by
the system, and what the system dropped all the same (its buffer full) is counted too
(``dropped_by_system``, from SO_RXQ_OVFL). A datagram from a source not in ``command_from`` (when
set) is refused (``wrong_source``) before its tag is even checked. Refusals are logged, the first
ones of each reason and then one in a thousand (a flood does not flood the log); all are counted by
the session.
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import socket
import struct
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError, PacketError, PortError
from estimator.onboard.config import TelemetryConfig
from estimator.onboard.ground.replay_state import ReplayState
from estimator.protocols.telemetry.commands import Command, CommandGate, as_ring, peek_command
from estimator.protocols.telemetry.definitions import REJECT_REASONS
from estimator.protocols.telemetry.keys import KeyRing
from estimator.protocols.telemetry.keys import load_key as load_key_ring

log = logging.getLogger("rover-onboard.link")
MAX_DATAGRAMS_PER_PASS = 512
"""Most datagrams read from the command port in one pass of the main loop."""
PASS_BUDGET_S = 0.010
"""Most wall time one pass spends on the command port (reading and checking)."""
RECEIVE_BUFFER_BYTES = 1 << 20
"""Receive buffer asked for the command port (Linux doubles it, capped at net.core.rmem_max): a burst of
about 2,500 small datagrams per MiB waits to be read; a larger backlog would only delay the good command
behind it (about 40 us of checking each)."""
SO_RXQ_OVFL = getattr(socket, "SO_RXQ_OVFL", 40)
"""Linux: each datagram read carries the count of those the system dropped before it (buffer full)."""
_DROPS = struct.Struct("=I")
LOG_FIRST = 10
"""Refusals of each reason logged one by one before only one in LOG_EVERY is."""
LOG_EVERY = 1000


def load_key(cfg: TelemetryConfig, environ: Mapping[str, str] | None = None) -> KeyRing | None:
    """The command key ring from the file or variable (keys.load_key's checks); None: no uplink."""
    try:
        return load_key_ring(cfg.key_file or None, cfg.key_env, environ, env_required=True)
    except ConfigError as exc:
        where = (f"telemetry.key_file={cfg.key_file!r}" if cfg.key_file
                 else f"telemetry.key_env={cfg.key_env!r}")
        raise ConfigError(f"{where}: {exc}") from None


def is_loopback(host: str) -> bool:
    """True when ``host`` is a loopback address or names one."""
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


def _sources(hosts: tuple[str, ...]) -> frozenset[str] | None:
    try:
        return frozenset(socket.gethostbyname(h) for h in hosts) if hosts else None
    except OSError as exc:
        raise ConfigError(f"telemetry.command_from={list(hosts)!r}: a host cannot be resolved "
                          f"({exc})") from None


class Uplink:
    """The command port: datagrams checked by source, key id, tag and window; the command or why not."""

    def __init__(self, cfg: TelemetryConfig, key: KeyRing | bytes, state_file: Path) -> None:
        ring = as_ring(key)
        self.state = ReplayState(state_file, ring)
        self.gate = CommandGate(ring, self.state.windows, self.state.commit)
        self.sources = _sources(cfg.command_from)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
            with contextlib.suppress(OSError):
                self.sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
            self.sock.bind((cfg.command_host, cfg.command_port))
        except OSError as exc:
            self.sock.close()
            raise PortError(f"telemetry: cannot bind the command port {cfg.command_host}:"
                            f"{cfg.command_port}: {exc}") from exc
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        if not is_loopback(cfg.command_host):
            log.warning("command port %s:%d is not on loopback (telemetry.command_host=%r): other hosts can "
                        "reach it; commands are taken only with a valid tag%s", *self.address[:2],
                        cfg.command_host, "" if self.sources is None else
                        f" from {', '.join(sorted(self.sources))}")
        self.datagrams = 0
        """Datagrams read from the port so far."""
        self.dropped_by_system = 0
        """Datagrams the system dropped before they could be read (the receive buffer was full)."""
        self.logged: dict[str, int] = {}

    def receive(self) -> list[tuple[bytes, Command | PacketError]]:
        """Datagrams waiting (bounded per pass), each checked: the command, or why it is refused."""
        out: list[tuple[bytes, Command | PacketError]] = []
        deadline = time.monotonic() + PASS_BUDGET_S
        for _ in range(MAX_DATAGRAMS_PER_PASS):
            try:
                data, ancillary, _, source = self.sock.recvmsg(2048, socket.CMSG_SPACE(_DROPS.size))
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                log.warning("command port: %s", exc)
                break
            self.datagrams += 1
            for level, kind, value in ancillary:
                if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(value) >= _DROPS.size:
                    self.dropped_by_system = _DROPS.unpack_from(value)[0]
            out.append((data, self._check(data, source)))
            if time.monotonic() > deadline:
                break
        return out

    def _check(self, data: bytes, source: Any) -> Command | PacketError:
        try:
            if self.sources is not None and source[0] not in self.sources:
                raise PacketError(f"from {source[0]}, allowed only {', '.join(sorted(self.sources))} "
                                  "(telemetry.command_from)", data, "wrong_source")
            return self.gate.check(data)
        except PacketError as exc:
            self._log(exc, data)
            return exc

    def _log(self, exc: PacketError, data: bytes) -> None:
        n = self.logged[exc.reason] = self.logged.get(exc.reason, 0) + 1
        if n <= LOG_FIRST or n % LOG_EVERY == 0:
            apid, seq = peek_command(data)
            tail = f"; further ones logged one in {LOG_EVERY}" if n == LOG_FIRST else ""
            more = f" ({n} so far{tail})"
            log.warning("command refused (%s): %s [apid 0x%03X seq %d]%s", exc.reason, exc, apid, seq,
                        more if n >= LOG_FIRST else "")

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
