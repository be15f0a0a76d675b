"""A scenario's ``[[commands]]`` in a HIL run: each one sent at its time as a ground tool sends it, and its
reply matched (scenarios.runners.link owns one ``CommandSchedule``).

A command is due ``at_s`` simulated seconds after the plan's origin (the onboard's first command, the
origin of the faults' ``start_s``). When it is due, the run's link thread encodes it, signs it with the
run's command key (the signing key of its ring, as rover-gse signs; sequence numbers from the wall-clock
second on, as rover-gse's first use) and sends it from its own socket to the run's command relay: it is
recorded on /commands there and waits out any ``link.uplink_delay`` before it goes on to the onboard,
exactly as a ground tool's command. The recorder matches each ``command_reply`` of the downlink to its
command by apid and sequence number. What is measured per command: when it was due and sent, how long
the relay held it (the uplink delay it met, on the delay line's clock: wall seconds times the pace),
when its reply reached the recorder and how long after the command left the relay (the onboard taking
it as it arrives; simulated seconds, the clock the devices and the faults run on, and wall seconds for
the record), and the reply itself.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from estimator.protocols.telemetry import REJECT_REASONS, KeyRing, definition, encode_command, peek_command
from scenarios.format.commands import ScheduledCommand

log = logging.getLogger(__name__)
REPLY_APID = definition("command_reply").apid
"""The apid of the onboard's command_reply (the recorder peeks every packet's header for it)."""


@dataclass
class CommandRecord:
    """One scheduled command as the run carried it out (times: simulated s; durations: s at the pace)."""

    command: ScheduledCommand
    index: int
    apid: int = 0
    cmd_seq: int | None = None
    due_s: float | None = None
    sent_s: float | None = None
    sent_wall_s: float | None = None
    arrived_wall_s: float | None = None
    relayed_wall_s: float | None = None
    held_s: float | None = None
    """How long the relay held it before passing it on (the uplink delay it met), wall s x the pace: the
    delay line's own clock."""
    relayed_s: float | None = None
    replied_s: float | None = None
    reply_after_s: float | None = None
    """From the command leaving the relay for the onboard to its reply reaching the recorder, simulated s
    (the clock of the devices the onboard reads: a host too loaded to run the world is not counted)."""
    reply_after_wall_s: float | None = None
    reply: dict[str, Any] | None = None

    def as_dict(self) -> dict[str, Any]:
        """The record for result.json and the recording (numbers rounded to the microsecond)."""
        def r(value: float | None) -> float | None:
            return None if value is None else round(value, 6)
        return {"index": self.index, **self.command.as_dict(), "cmd_seq": self.cmd_seq,
                "due_s": r(self.due_s), "sent_s": r(self.sent_s), "held_s": r(self.held_s),
                "relayed_s": r(self.relayed_s), "replied_s": r(self.replied_s),
                "reply_after_s": r(self.reply_after_s), "reply_after_wall_s": r(self.reply_after_wall_s),
                "reply": self.reply}


class CommandSchedule:
    """The run's scheduled commands: sent when due (``tick``), followed through the relay, replies matched."""

    def __init__(self, commands: Sequence[ScheduledCommand], relay: tuple[str, int],
                 sim_time: Callable[[], float], origin: Callable[[], float | None], speed: float = 1.0,
                 first_seq: int | None = None) -> None:
        self.records = [CommandRecord(c, i, definition(c.command, "tc").apid) for i, c in enumerate(commands)]
        self._order = sorted(self.records, key=lambda rec: (rec.command.at_s, rec.index))
        self.relay = relay
        self.sim_time, self.origin, self.speed = sim_time, origin, float(speed)
        self.next_seq = int(time.time()) if first_seq is None else int(first_seq)
        self._by_seq: dict[int, CommandRecord] = {}
        self._lock = threading.Lock()
        self.send_errors = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))

    @property
    def waiting(self) -> bool:
        """Some command sent and not answered yet (the recorder looks for replies only then)."""
        return any(rec.reply is None for rec in self._by_seq.values())

    def tick(self, ring: KeyRing | None) -> int:
        """Send every command due by now (in at_s order); the number sent. Nothing before the origin."""
        origin = self.origin()
        if origin is None or not self._order:
            return 0
        if ring is None:  # the HIL runner always gives the onboard a key with the link: never expected
            if not self.send_errors:
                log.error("scheduled commands: the run has no command key; none is sent")
            self.send_errors += 1
            return 0
        now = self.sim_time()
        sent = 0
        while self._order and origin + self._order[0].command.at_s <= now:
            self._send(self._order.pop(0), ring, origin, now)
            sent += 1
        return sent

    def _send(self, rec: CommandRecord, ring: KeyRing, origin: float, now: float) -> None:
        seq, self.next_seq = self.next_seq, self.next_seq + 1
        packet = encode_command(rec.command.command, seq, ring, dict(rec.command.fields))
        with self._lock:
            rec.cmd_seq, rec.due_s, rec.sent_s = seq, origin + rec.command.at_s, now
            rec.sent_wall_s = time.monotonic()
            self._by_seq[seq] = rec
        try:
            self.sock.sendto(packet, self.relay)
        except OSError as exc:
            self.send_errors += 1
            log.warning("scheduled command %s #%d not sent to the relay: %s", rec.command.command, seq, exc)
        else:
            log.info("scheduled command %s #%d sent at t = %.3f s (due %.3f s)", rec.command.command, seq,
                     now, rec.due_s)

    def _ours(self, data: bytes) -> CommandRecord | None:
        apid, seq = peek_command(data)
        rec = self._by_seq.get(seq)
        return rec if rec is not None and rec.apid == apid else None

    def arrived(self, data: bytes) -> None:
        """A datagram reached the relay: if it is one of ours, when."""
        with self._lock:
            rec = self._ours(data)
            if rec is not None and rec.arrived_wall_s is None:
                rec.arrived_wall_s = time.monotonic()

    def relayed(self, data: bytes) -> None:
        """The relay passed a datagram on to the onboard: if it is one of ours, how long it was held."""
        with self._lock:
            rec = self._ours(data)
            if rec is None or rec.relayed_wall_s is not None:
                return
            rec.relayed_wall_s, rec.relayed_s = time.monotonic(), self.sim_time()
            start = rec.arrived_wall_s if rec.arrived_wall_s is not None else rec.sent_wall_s
            rec.held_s = (rec.relayed_wall_s - (start or rec.relayed_wall_s)) * self.speed

    def reply(self, values: Mapping[str, Any]) -> bool:
        """A command_reply's field values from the downlink: matched to its command (False: not ours)."""
        with self._lock:
            rec = self._by_seq.get(int(values.get("cmd_seq", -1)))
            if rec is None or rec.apid != int(values.get("command_apid", -1)) or rec.reply is not None:
                return False
            reason = REJECT_REASONS.get(int(values.get("reason", 3)), "malformed")
            rec.reply = {"accepted": bool(values.get("accepted")), "reason": reason,
                         "detail": str(values.get("detail", "")), "onboard_t_s": values.get("t_s")}
            rec.replied_s = self.sim_time()
            if rec.relayed_wall_s is not None and rec.relayed_s is not None:
                rec.reply_after_s = rec.replied_s - rec.relayed_s
                rec.reply_after_wall_s = time.monotonic() - rec.relayed_wall_s
            return True

    def report(self) -> list[dict[str, Any]]:
        """Every scheduled command as carried out, in file order."""
        with self._lock:
            return [rec.as_dict() for rec in self.records]

    def metrics(self) -> dict[str, float]:
        """The commands' metrics (``metrics_of``)."""
        with self._lock:
            return metrics_of(self.records)

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


def metrics_of(records: Sequence[CommandRecord]) -> dict[str, float]:
    """The scheduled commands' metrics (scenarios.format.metrics: commands_*, command_*); a run without
    [[commands]] has them too (0 scheduled)."""
    sent = [rec for rec in records if rec.cmd_seq is not None]
    answered = [rec for rec in sent if rec.reply is not None]
    accepted = sum(bool(rec.reply and rec.reply["accepted"]) for rec in answered)
    held = [rec.held_s for rec in sent if rec.held_s is not None]
    after = [math.inf if rec.reply_after_s is None else rec.reply_after_s for rec in sent]
    return {"commands_scheduled": len(records), "commands_sent": len(sent),
            "commands_answered": len(answered), "commands_accepted": accepted,
            "commands_refused": len(answered) - accepted, "commands_unanswered": len(sent) - len(answered),
            "command_held_max_s": max(held, default=0.0), "command_held_min_s": min(held, default=0.0),
            "command_reply_max_s": max(after, default=0.0)}
