"""The onboard's ground link: telemetry out, commands in and executed on the controller and slip stage.

Commands act for real: ``stop_wheels`` holds the wheels at 0 until ``resume`` (every drive command
of the plan is held at 0 meanwhile); ``set_scanning`` stops or restarts the LRF stream and, while
off, no line is used; ``new_reference`` makes the controller sweep a new standing reference (wheels
held) and the slip stage rebuild its map from it; ``ack_alarm`` acknowledges one alarm or all, and
the acknowledged set goes down at once and every second (``alarm_acks``), so every ground tool on
the downlink shows the same acknowledgements.
A command that cannot apply now is refused with ``not_applicable``; every refusal is counted by
reason. A flood stays bounded: summary.json lists the first ``LISTED_MAX`` commands accepted and
refused (all are counted), and at most ``UNAUTHENTICATED_REPLIES_PER_PASS`` refusals of datagrams that
did not authenticate are answered per pass (the rest counted as ``replies_suppressed``).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

from estimator.errors import PacketError
from estimator.mapping.pipeline import LineResult
from estimator.onboard.config import OnboardConfig
from estimator.onboard.ground.heartbeat import Heartbeat, new_boot_id
from estimator.onboard.ground.link import Downlink, Uplink, load_key, reply_values, write_endpoints
from estimator.onboard.ground.replay_state import STATE_FILE
from estimator.onboard.ground.telemetry_out import TelemetryOut, health_counters, line_counters
from estimator.onboard.ports import GroundPort
from estimator.protocols.telemetry import ALL_ALARMS, Command, ack_fields
from estimator.slip.travel import TravelRecord

log = logging.getLogger("rover-onboard.ground")
LISTED_MAX = 200
"""Commands accepted, and refused, listed one by one in summary.json (the rest only counted)."""
UNAUTHENTICATED_REPLIES_PER_PASS = 4
"""Refusals answered per pass among datagrams that did not authenticate (no reply amplifies a flood)."""
UNAUTHENTICATED = frozenset({"bad_tag", "unknown_key", "wrong_source", "truncated", "bad_length", "malformed",
                             "unknown_apid", "unknown_command"})
REFUSAL_GROUPS = {"commands_refused_auth": ("bad_tag", "unknown_key", "wrong_source"),
                  "commands_refused_replay": ("old_sequence", "sequence_out_of_window"),
                  "commands_refused_malformed": ("truncated", "bad_length", "malformed", "unknown_apid",
                                                 "unknown_command")}
"""device_health's refusal counters and the reasons each sums."""


class SerialDownlink:
    """A Downlink whose sends are serialised by a lock: the main loop and the heartbeat thread share it."""

    def __init__(self, down: Downlink) -> None:
        self.down = down
        self.lock = threading.Lock()

    def send(self, name: str, t_s: float, values: Mapping[str, Any]) -> bytes:
        """Downlink.send under the lock."""
        with self.lock:
            return self.down.send(name, t_s, values)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.down, name)


class GroundLink:
    """Downlink, uplink and the command executor of one run; ``app``: the onboard app as a GroundPort."""

    def __init__(self, cfg: OnboardConfig, app: GroundPort) -> None:
        tcfg = cfg.telemetry
        self.app = app
        key = load_key(tcfg)
        self.down: Any = SerialDownlink(Downlink(tcfg, key))     # tagged with the command key
        self.out = TelemetryOut(cast(Downlink, self.down), tcfg.health_period_s, tcfg.tiles)
        self.monotonic = time.monotonic
        """The periodic counters are due on this clock (each pass), not on device time, which stands
        still while the main loop is busy."""
        self.boot_id = new_boot_id()
        self.heartbeat: Heartbeat | None = None
        self.up: Uplink | None = None
        try:
            state = Path(tcfg.replay_state_file or Path(cfg.output_dir) / STATE_FILE)
            self.up = Uplink(tcfg, key, state) if key is not None else None
            write_endpoints(Path(cfg.output_dir), self.up, tcfg)
        except Exception:
            self.close()
            raise
        self.acknowledged: set[int] = set()
        self.accepted: list[dict[str, Any]] = []
        self.refused: list[dict[str, Any]] = []
        self.accepted_total = 0
        self.by_reason: dict[str, int] = {}
        self.replies_suppressed = 0
        status = getattr(app, "heartbeat", None)
        if status is not None:
            self.heartbeat = Heartbeat(status, self._send_status)
            self.heartbeat.start()

    def _send_status(self, t_s: float, values: Mapping[str, Any]) -> None:
        self.down.send("status", t_s, {"boot_id": self.boot_id, **values})

    def poll(self, t_s: float) -> None:
        """Execute waiting commands and answer each; send the periodic packets when due."""
        if self.up is not None:
            budget = UNAUTHENTICATED_REPLIES_PER_PASS
            for data, outcome in self.up.receive():
                budget -= self._answer(t_s if math.isfinite(t_s) else 0.0, data, outcome, budget > 0)
        if math.isfinite(t_s) and self.out.due(self.monotonic()):
            status = self.app.status()
            refused = {name: sum(self.by_reason.get(r, 0) for r in reasons)
                       for name, reasons in REFUSAL_GROUPS.items()}
            health = {**health_counters(status), "commands_accepted": self.accepted_total,
                      "commands_rejected": self.rejected_total, **refused}
            self.out.counters(t_s, line_counters(status), health)
            self.send_acks(t_s)

    def line(self, phase: str, result: LineResult) -> None:
        """One processed line of a sweep: its attitude, profile and changed map tiles."""
        self.out.line(phase, result)

    def record(self, rec: TravelRecord, persist_s: float) -> None:
        """One moving line's travel/slip record: its alarm changes and the estimator state."""
        self.out.record(rec, persist_s)

    def _answer(self, t_s: float, data: bytes, outcome: Command | PacketError, may_reply: bool) -> int:
        """Execute or refuse one datagram, count it and answer it; 1 if it used the unauthenticated
        reply budget (0 otherwise)."""
        refusal = ""
        if isinstance(outcome, Command):
            try:
                refusal = self.execute(outcome)
            except PacketError as exc:  # authenticated, but an argument out of its range
                outcome = exc
        entry = {"t_s": t_s, **reply_values(data, outcome, 0, refusal)}
        if isinstance(outcome, PacketError) or refusal:
            reason = outcome.reason if isinstance(outcome, PacketError) else "not_applicable"
            self.by_reason[reason] = self.by_reason.get(reason, 0) + 1
            if len(self.refused) < LISTED_MAX:
                self.refused.append(entry)
        else:
            self.accepted_total += 1
            if len(self.accepted) < LISTED_MAX:
                self.accepted.append({"t_s": t_s, "name": outcome.name, "cmd_seq": outcome.cmd_seq,
                                      "key_id": outcome.key_id, **dict(outcome.values)})
        entry["rejected_total"] = self.rejected_total
        unauthenticated = isinstance(outcome, PacketError) and outcome.reason in UNAUTHENTICATED
        if unauthenticated and not may_reply:
            self.replies_suppressed += 1
            return 0
        self.down.send("command_reply", t_s, {k: v for k, v in entry.items() if k != "t_s"})
        if isinstance(outcome, Command) and outcome.name == "ack_alarm" and not refusal:
            self.send_acks(t_s)              # every tool on the downlink shows it now, not in a second
        return int(unauthenticated)

    def send_acks(self, t_s: float) -> None:
        """The alarm_acks packet: which of the latest alarm changes are acknowledged (by any tool)."""
        self.down.send("alarm_acks", t_s, ack_fields(self.acknowledged, self.out.alarms_sent))

    def execute(self, cmd: Command) -> str:
        """Carry out one authenticated command; '' when done, else why it does not apply."""
        log.info("command %s #%d %s", cmd.name, cmd.cmd_seq, dict(cmd.values))
        if cmd.name == "ack_alarm":
            alarm_id = cmd["alarm_id"]
            if alarm_id != ALL_ALARMS and alarm_id >= self.out.alarms_sent:
                return f"no alarm {alarm_id}"
            self.acknowledged.update(range(self.out.alarms_sent) if alarm_id == ALL_ALARMS else (alarm_id,))
            return ""
        if cmd.name == "stop_wheels":
            return self.app.hold_wheels(True)
        if cmd.name == "resume":
            return self.app.hold_wheels(False)
        if cmd.name == "set_scanning":
            if cmd["on"] not in (0, 1):
                raise PacketError(f"set_scanning.on={cmd['on']}: allowed 0 or 1", b"", "bad_argument")
            return self.app.set_scanning(bool(cmd["on"]))
        if cmd.name == "new_reference":
            return self.app.new_reference()
        return f"unknown command {cmd.name}"

    @property
    def rejected_total(self) -> int:
        """Commands refused so far (bad tag, old sequence, malformed, not applicable)."""
        return sum(self.by_reason.values())

    def summary(self) -> dict[str, Any]:
        """The link's counters for summary.json."""
        up = self.up
        return {"packets_sent": self.down.sent, "send_errors": self.down.send_errors,
                "packets_by_kind": dict(self.down.by_kind), "alarms_sent": self.out.alarms_sent,
                "commands_accepted": self.accepted_total, "commands_rejected": self.rejected_total,
                "commands_rejected_by_reason": dict(self.by_reason), "accepted": self.accepted,
                "rejected": self.refused, "listed_max": LISTED_MAX,
                "command_datagrams": 0 if up is None else up.datagrams,
                "command_datagrams_dropped": 0 if up is None else up.dropped_by_system,
                "replies_suppressed": self.replies_suppressed,
                "replay_state_file": None if up is None else str(up.state.path),
                "key_ids": [] if up is None else list(up.gate.ring.ids),
                "alarms_acknowledged": sorted(self.acknowledged), "boot_id": self.boot_id,
                "status_sent": self.heartbeat.sent if self.heartbeat is not None else 0,
                "command_port": None if self.up is None else f"{self.up.address[0]}:{self.up.address[1]}"}

    def close(self) -> None:
        """Stop the heartbeat, close both sockets."""
        if self.heartbeat is not None:
            self.heartbeat.stop()
        self.down.close()
        if self.up is not None:
            self.up.close()

