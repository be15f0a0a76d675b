"""Command verification (plain Python), as Yamcs verifies a command: its stages, each with a timeout.

The stages and the packet each comes from:

    sent        the tool sent it (and each resend of the same bytes: ``tries``)
    received    the rover's ``command_reply`` came; the onboard sends one reply, after it executed or
                refused the command, so *received* and *accepted* are the same packet (a copy refused as
                ``old_sequence`` after a resend says an earlier copy got through and its reply was lost)
    accepted    that reply's ``accepted``, or refused with its ``reason`` and ``detail``
    done        the effect seen in the rover's ``status`` packet (1 Hz) after the reply: ``stop_wheels``
                wheels held, ``resume`` wheels not held, ``set_scanning`` scanning as asked,
                ``new_reference`` the plan's phase leaves ``moving`` (``to_start`` or ``reference``: the
                new sweep begun); ``ack_alarm`` has no telemetry of its own: accepted is done

Timeouts: *received* by ``reply_timeout_s`` x ``tries`` after the first send (the uplink resends the same
bytes every ``reply_timeout_s``, 2 s, 3 tries by default: NO REPLY after 6 s); *done* by ``done_timeout_s``
(5 s by default) after the reply. A command with no reply raises the NO REPLY alarm, one whose effect is
not seen in time the NOT DONE alarm; both have the other alarms' lifecycle (``gse.models.alarms``:
acknowledge, shelve, the latch). NO REPLY clears when the rover answers a later command (a resend, say);
NOT DONE when the effect is seen after all or a later same command is verified. Every stage change is an
event with the command's whole record (``CommandRecord.to_dict``): a session archive replays the table
as it was from those events alone (``apply``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from estimator.protocols.telemetry import PHASES
from gse.models.alarm_history import HistoryEntry, utc_text
from gse.models.alarms import Alarm, AlarmModel
from gse.models.events import Event, EventLog

DONE_TIMEOUT_S = 5.0
"""Seconds after its reply within which a command's effect must show in the status packet (1 Hz)."""
NO_REPLY, NOT_DONE = 2, 1
"""The command alarms' levels (their own source, ``command``): no reply in time; effect not seen in time."""
ALARM_NAMES = {NO_REPLY: "NO REPLY", NOT_DONE: "NOT DONE"}
FINAL = ("no reply", "refused", "done", "not done")
"""Outcomes after which a command waits for nothing more (``not done`` may still turn ``done`` late)."""


def _effect(name: str, values: Mapping[str, Any]) -> tuple[str, Callable[[Mapping[str, Any]], bool]] | None:
    """What the status packet shows once the command took effect: (a description, a test); None if it
    shows nothing (ack_alarm)."""
    if name == "stop_wheels":
        return "wheels held", lambda s: bool(s.get("wheels_stopped"))
    if name == "resume":
        return "wheels not held", lambda s: not s.get("wheels_stopped", 1)
    if name == "set_scanning":
        on = bool(values.get("on", 1))
        return f"scanning {'on' if on else 'off'}", lambda s: bool(s.get("scanning", not on)) == on
    if name == "new_reference":
        return "phase to_start or reference", lambda s: PHASES.get(int(s.get("phase", -1))) in (
            "to_start", "reference")
    return None


@dataclass
class CommandRecord:
    """One command and its stages (times: UTC text, onboard time, the operator's clock)."""

    number: int
    name: str
    cmd_seq: int
    values: dict[str, int]
    sent_utc: str
    sent_t_s: float
    sent_s: float
    reply_timeout_s: float
    tries_max: int
    tries: int = 1
    done_timeout_s: float = DONE_TIMEOUT_S
    resend_of: int | None = None
    reply_utc: str = ""
    reply_t_s: float = math.nan
    reply_s: float = math.nan
    accepted: bool | None = None
    reason: str = ""
    detail: str = ""
    done_utc: str = ""
    done_t_s: float = math.nan
    effect: str = ""
    outcome: str = "pending"
    """pending, accepted (waiting for its effect), no reply, refused, done, not done."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN as None)."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CommandRecord:
        """A record from ``to_dict``'s output (None floats back to NaN)."""
        names = {f.name: f for f in fields(cls)}
        kw: dict[str, Any] = {k: (math.nan if v is None and str(names[k].type) == "float" else v)
                              for k, v in d.items() if k in names}
        return cls(**kw)

    @property
    def reply_timeout_total_s(self) -> float:
        """The received stage's timeout: every try's wait."""
        return self.reply_timeout_s * self.tries_max

    def stage_texts(self) -> dict[str, str]:
        """Each stage as the command table shows it."""
        sent = self.sent_utc[11:23] + (f" (try {self.tries} of {self.tries_max})" if self.tries > 1 else "")
        if self.outcome == "no reply":
            received = f"NO REPLY in {self.reply_timeout_total_s:g} s ({self.tries} tries)"
        elif self.reply_utc:
            onboard = f" t={self.reply_t_s:.2f}" if math.isfinite(self.reply_t_s) else ""
            received = self.reply_utc[11:23] + onboard
        else:
            received = f"waiting (timeout {self.reply_timeout_total_s:g} s)"
        if self.accepted is True:
            accepted = "ACCEPTED"
        elif self.accepted is False:
            accepted = f"REFUSED {self.reason}: {self.detail}"
        elif self.reason == "old_sequence":
            accepted = "an earlier copy got through (this copy refused as old)"
        else:
            accepted = ""
        if self.outcome == "done":
            done = f"{self.effect} {self.done_utc[11:23]}" if self.effect else "done (accepted: no telemetry)"
        elif self.outcome == "not done":
            done = f"NOT SEEN: {self.effect} in {self.done_timeout_s:g} s" if self.effect else "NOT DONE"
        elif self.outcome == "accepted":
            done = f"waiting for {self.effect}"
        else:
            done = ""
        return {"sent": sent, "received": received, "accepted": accepted, "done": done}


class CommandAlarms(AlarmModel):
    """The command alarms (NO REPLY, NOT DONE): the alarm model's lifecycle on a condition the tool judges."""

    def __init__(self, utc: Callable[[], float]) -> None:
        super().__init__(stale_after_s=1e9, suppress_lower=False, source="command")
        self.utc = utc

    def set_condition(self, level: int, active: bool, count: int, timeout_s: float, t_s: float,
                      now_s: float, note: str = "") -> None:
        """Raise (or update) the alarm of ``level`` while ``active``, clear it when no longer."""
        alarm = self.alarms.get((self.source, level))
        if active and alarm is None:
            self.occurrences += 1
            alarm = Alarm(self.source, level, float(count), timeout_s, math.nan, since_t_s=t_s, first_t_s=t_s,
                          last_t_s=t_s, occurrence=self.occurrences)
            self.alarms[alarm.key] = alarm
            self.every.append(alarm)
            self._log("raised", alarm, t_s, now_s, note=note)
        elif active and alarm is not None and not alarm.active:    # re-raised while latched or shelved
            alarm.value, alarm.threshold, alarm.since_t_s, alarm.last_t_s = float(count), timeout_s, t_s, t_s
            alarm.active, alarm.acked, alarm.cleared_t_s = True, False, None
            alarm.count += 1
            self._log("raised", alarm, t_s, now_s, note=note)
        elif active and alarm is not None:
            alarm.value = float(count)
        elif not active and alarm is not None and alarm.active:
            alarm.active, alarm.cleared_t_s = False, t_s
            self._log("cleared", alarm, t_s, now_s, value=float(count))
            if alarm.acked and alarm.shelved_until_s is None:      # normal again: gone to the history
                self.alarms.pop(alarm.key, None)

    def name_of(self, level: int) -> str:
        """The alarm's name for the operator."""
        return ALARM_NAMES.get(level, f"command level {level}")


@dataclass
class CommandTracker:
    """Every command of the session with its stages, the command alarms, and the events they make."""

    events: EventLog
    utc: Callable[[], float]
    done_timeout_s: float = DONE_TIMEOUT_S
    records: list[CommandRecord] = field(default_factory=list)
    live: bool = True
    """False in the replay of a session archive: the records come from its events (``apply``) only."""

    def __post_init__(self) -> None:
        self.alarms = CommandAlarms(lambda: self.utc())

    def reset(self) -> None:
        """Forget every command and command alarm (a replay sought back: rebuilt from its events)."""
        self.records.clear()
        self.alarms = CommandAlarms(lambda: self.utc())

    def by_seq(self, cmd_seq: int) -> CommandRecord | None:
        """The latest command with this sequence number."""
        return next((r for r in reversed(self.records) if r.cmd_seq == cmd_seq), None)

    def _emit(self, kind: str, text: str, r: CommandRecord, t_s: float) -> None:
        self.events.add(kind, text, t_s, self.utc(), record=r.to_dict())

    # --- live ---------------------------------------------------------------------------------
    def sent(self, name: str, cmd_seq: int, values: Mapping[str, int], now_s: float, t_s: float,
             reply_timeout_s: float, tries: int, resend_of: int | None = None) -> CommandRecord:
        """A command has left: its sent stage."""
        r = CommandRecord(len(self.records) + 1, name, cmd_seq, dict(values), utc_text(self.utc()), t_s,
                          now_s, reply_timeout_s, tries, done_timeout_s=self.done_timeout_s,
                          resend_of=resend_of)
        self.records.append(r)
        again = f" (resend of #{resend_of})" if resend_of is not None else ""
        args = "".join(f" {k}={v}" for k, v in values.items())
        self._emit("command", f"#{r.number} {name}{args} seq {cmd_seq} sent{again}", r, t_s)
        return r

    def reply(self, values: Mapping[str, Any], t_s: float, now_s: float) -> CommandRecord | None:
        """A command_reply: received and accepted (or refused) of its command; None if not this tool's."""
        if not self.live:
            return None
        r = self.by_seq(int(values.get("cmd_seq", -1)))
        if r is None or r.outcome not in ("pending", "no reply"):
            return None
        r.reply_utc, r.reply_t_s, r.reply_s = utc_text(self.utc()), t_s, now_s
        reason = str(values.get("reason", ""))
        r.reason, r.detail = reason, str(values.get("detail", ""))
        if bool(values.get("accepted")):
            r.accepted, r.reason = True, ""
            effect = _effect(r.name, r.values)
            r.effect = effect[0] if effect else ""
            r.outcome = "accepted" if effect else "done"
            if not effect:
                r.done_utc, r.done_t_s = r.reply_utc, t_s
        elif reason == "old_sequence" and r.tries > 1:     # an earlier copy ran; its reply was lost
            effect = _effect(r.name, r.values)
            r.effect = effect[0] if effect else ""
            r.outcome = "accepted" if effect else "done"
        else:
            r.accepted, r.outcome = False, "refused"
        verdict = {"accepted": "ACCEPTED", "done": "ACCEPTED (done: no telemetry of its own)",
                   "refused": f"REFUSED ({r.reason}: {r.detail})"}.get(r.outcome, r.outcome)
        if r.reason == "old_sequence" and r.accepted is None:
            verdict = "copy refused as old: an earlier copy got through"
        self._emit("reply", f"#{r.number} {r.name} seq {r.cmd_seq}: {verdict}", r, t_s)
        self._judge(now_s, t_s)
        return r

    def status(self, status: Mapping[str, Any], t_s: float, now_s: float) -> None:
        """A status packet: the done stage of each accepted command whose effect it shows."""
        if not self.live:
            return
        for r in self.records:
            if r.outcome not in ("accepted", "not done"):
                continue
            effect = _effect(r.name, r.values)
            if effect is not None and effect[1](status):
                late = " (late)" if r.outcome == "not done" else ""
                r.outcome, r.done_utc, r.done_t_s = "done", utc_text(self.utc()), t_s
                self._emit("verification", f"#{r.number} {r.name} done{late}: {r.effect} in the status "
                           "packet", r, t_s)
        self._judge(now_s, t_s)

    def tick(self, now_s: float, t_s: float, tries: Mapping[int, int], unanswered: set[int]) -> None:
        """The uplink's resends (``tries`` by sequence number) and given-up commands; the done timeouts."""
        if not self.live:
            return
        for r in self.records:
            if r.outcome == "pending" and r.cmd_seq in tries and tries[r.cmd_seq] != r.tries:
                r.tries = tries[r.cmd_seq]
                self._emit("command", f"#{r.number} {r.name} seq {r.cmd_seq}: no reply in "
                           f"{r.reply_timeout_s:g} s, sent again (try {r.tries} of {r.tries_max})", r, t_s)
            elif r.outcome == "pending" and r.cmd_seq in unanswered:
                r.outcome = "no reply"
                self._emit("verification", f"#{r.number} {r.name} seq {r.cmd_seq}: NO REPLY after {r.tries} "
                           f"tries ({r.reply_timeout_total_s:g} s); not known to have run", r, t_s)
            elif r.outcome == "accepted" and now_s - r.reply_s > self.done_timeout_s:
                r.outcome = "not done"
                self._emit("verification", f"#{r.number} {r.name} seq {r.cmd_seq}: NOT DONE: {r.effect} not "
                           f"seen in the status packet within {self.done_timeout_s:g} s", r, t_s)
        self._judge(now_s, t_s)

    # --- the alarms ---------------------------------------------------------------------------
    def open_no_reply(self) -> list[CommandRecord]:
        """Commands without a reply and no reply to any command sent after them."""
        out = []
        for i, r in enumerate(self.records):
            if r.outcome == "no reply" and not any(
                    later.reply_utc for later in self.records[i + 1:]):
                out.append(r)
        return out

    def open_not_done(self) -> list[CommandRecord]:
        """Commands accepted whose effect was not seen in time, not since verified by a later same command."""
        out = []
        for i, r in enumerate(self.records):
            if r.outcome == "not done" and not any(
                    later.name == r.name and later.values == r.values and later.outcome in ("done", "refused")
                    for later in self.records[i + 1:]):
                out.append(r)
        return out

    def _judge(self, now_s: float, t_s: float) -> None:
        """The command alarms' conditions now."""
        for level, open_, timeout in ((NO_REPLY, self.open_no_reply(), self._reply_timeout()),
                                      (NOT_DONE, self.open_not_done(), self.done_timeout_s)):
            note = ", ".join(f"#{r.number} {r.name} seq {r.cmd_seq}" for r in open_[-3:])
            self.alarms.set_condition(level, bool(open_), len(open_), timeout, t_s, now_s, note)

    def _reply_timeout(self) -> float:
        return self.records[-1].reply_timeout_total_s if self.records else math.nan

    # --- replay -------------------------------------------------------------------------------
    def apply(self, event: Event, now_s: float) -> None:
        """A recorded event: the command record it carries replaces the table's (a session archive's replay);
        the alarms are judged again from the records."""
        record = event.data.get("record")
        if not isinstance(record, dict):
            return
        try:
            r = CommandRecord.from_dict(record)
        except (TypeError, ValueError):
            return
        while len(self.records) < r.number:
            self.records.append(r)
        self.records[r.number - 1] = r
        self._judge(now_s, event.t_s)

    def label(self, e: HistoryEntry) -> str:
        """A command alarm's name in the event log."""
        return f"command {self.alarms.name_of(e.level)}"

    def alarm_summary(self) -> list[dict[str, Any]]:
        """Every change of the command alarms (raised, cleared, acknowledged, shelved), in order."""
        return [{"event": e.event, "name": self.alarms.name_of(e.level), "utc": e.utc,
                 "t_s": e.t_s if math.isfinite(e.t_s) else None, "commands": e.value if math.isfinite(e.value)
                 else None, "state": e.state, "note": e.note} for e in self.alarms.history.entries]

    def summary(self) -> list[dict[str, Any]]:
        """Every command with its stages, for the headless summary and the command log's export."""
        return [r.to_dict() for r in self.records]
