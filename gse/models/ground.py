"""The ground model (plain Python): datagrams in, through the telemetry document's decoder, into the models.

Every datagram is split into packets with the interface document's own codec. A packet that does
not decode is counted by kind and reason (the codec's ``PacketError.reason``), and the rest of a
damaged datagram is counted once, as one refused packet; nothing raises out of ``ingest``.
Bench-only kinds go to the store's bench namespace, never into the rover's series or alarms.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from estimator.errors import PacketError
from estimator.protocols.telemetry import (
    BY_APID,
    LEVELS,
    REJECT_REASONS,
    SCENARIO_STATES,
    Packet,
    TelemetryGate,
    acked_ids,
)
from estimator.protocols.telemetry.codec import read_header
from estimator.protocols.telemetry.definitions import LEVEL_THRESHOLDS, PRIMARY_HEADER_BYTES
from gse.models.alarms import AlarmModel
from gse.models.counters import UNREADABLE, PacketCounters
from gse.models.limits import LimitMonitor, LimitSet
from gse.models.store import BENCH, ROVER, TelemetryStore
from gse.models.terrain import TerrainModel
from gse.models.trend import LevelClock

ROVER_CHANNELS = {
    "state": ("travel_m", "travel_sigma_m", "travel_cmd_m", "slip", "slip_sigma", "slip_raw", "alarm_level",
              "filter_travel_m", "travel_sum_m", "travel_cmd_sum_m"),
    "attitude": ("roll_rad", "pitch_rad", "tilt_rad", "x_m", "y_m", "z_m"),
    "lines": ("received", "accepted", "processed", "rejected", "lost"),
    "alarm": ("level", "value", "threshold", "sigma"),
}
BENCH_CHANNELS = {"truth": ("true_slip", "true_travel_m", "x_m", "y_m", "roll_rad", "pitch_rad")}
RESTART_BACK_S = 2.0
"""Onboard time going back by more than this (s) within one kind of packet is a rover restart (or a new
run): a new session. Each kind's times only grow within a boot; across kinds they do not (a busy onboard
stamps its counters with the bus time while the lines it still works on are seconds older)."""


class Unusable(ValueError):
    """A packet that decodes but cannot be shown (a level the document does not define, a bad tile)."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def _level(p: Packet, name: str) -> int:
    """A stuck-risk level field, refused unless the telemetry document defines it."""
    level = int(p[name])
    if level not in LEVELS:
        allowed = ", ".join(f"{k} ({v})" for k, v in LEVELS.items())
        raise Unusable("bad_level", f"{name}={level}: allowed {allowed}")
    return level


@dataclass
class ScenarioLive:
    """What the bench said about the scenario run: progress, the verdict and each criterion."""

    scenario: str = ""
    state: str = ""
    elapsed_s: float = math.nan
    duration_s: float = math.nan
    verdict: dict[str, Any] | None = None
    criteria: dict[int, dict[str, Any]] = field(default_factory=dict)


@dataclass
class CommandLog:
    """Commands sent up and the rover's replies (accepted, or rejected with the reason)."""

    sent: list[dict[str, Any]] = field(default_factory=list)
    replies: list[dict[str, Any]] = field(default_factory=list)

    @property
    def rejected(self) -> list[dict[str, Any]]:
        """The replies that refused a command."""
        return [r for r in self.replies if not r["accepted"]]


class GroundModel:
    """Everything the tool shows, fed by datagrams; ``now`` is the operator's clock (s)."""

    def __init__(self, now: Callable[[], float], stale_after_s: float = 2.0,
                 stuck_threshold: float = LEVEL_THRESHOLDS[3],
                 levels: dict[int, float] | None = None, key: bytes | None = None,
                 limits: LimitSet | None = None) -> None:
        self.now = now
        self.gate = TelemetryGate(key, quiet_s=stale_after_s)
        """Tag (with a key), bounds and replay checks of every packet (estimator.protocols.telemetry)."""
        self.store = TelemetryStore()
        for name, fields in ROVER_CHANNELS.items():
            self.store.define(name, fields)
        for name, fields in BENCH_CHANNELS.items():
            self.store.define(name, fields, origin=BENCH)
        self.alarms = AlarmModel(stale_after_s=stale_after_s)
        self.alarms.thresholds.update(levels or {})
        self.stuck_threshold = stuck_threshold
        self.limit_set = limits or LimitSet()
        self.limits = LimitMonitor(self.limit_set, self.alarms)
        """The ground's limits (gse/models/limits.py), each raising alarms of its own in ``alarms``."""
        self.counters = PacketCounters()
        self.terrain = TerrainModel()
        self.level = LevelClock()
        self.scenario = ScenarioLive()
        self.commands = CommandLog()
        self.health: dict[str, Any] = {}
        self.status: dict[str, Any] = {}
        """The latest heartbeat (status packet): boot id, phase, switches, device ages; rx_s when it came."""
        self.last_reject_reason = ""
        self.listeners: list[Callable[[Packet], None]] = []
        self._sums = (-1, 0.0, 0.0)
        self.sessions: list[dict[str, Any]] = []
        """Each rover restart seen (a new session of the displays): why, operator's time, onboard times."""
        self.boot_id: int | None = None
        self._last_rover_t = math.nan
        self._last_t_by_kind: dict[str, float] = {}

    def ingest(self, datagram: bytes) -> list[Packet]:
        """Decode one datagram (one or more packets back to back) and apply what decodes."""
        raw, pos, out = bytes(datagram), 0, []
        if not raw:
            self.counters.bad(UNREADABLE, "truncated", "an empty datagram (0 bytes)")
        while pos < len(raw):
            try:
                chunk = self._next_packet(raw, pos)
                packet = self.gate.check(chunk, self.now())
            except PacketError as exc:
                self.counters.bad(_kind_of(raw[pos:]), exc.reason, str(exc), len(raw) - pos)
                break
            pos += len(chunk)
            try:
                self.apply(packet)
            except Unusable as exc:                                 # decodes, but means nothing shown
                self.counters.bad(packet.name, exc.reason, str(exc), len(chunk), packet.seq_count)
                continue
            except (ValueError, TypeError, KeyError, OverflowError) as exc:   # decodes, but cannot be used
                self.counters.bad(packet.name, "unusable", f"{type(exc).__name__}: {exc}", len(chunk),
                                  packet.seq_count)
                continue
            self.counters.ok(packet.name, len(chunk), packet.seq_count)
            out.append(packet)
        return out

    @staticmethod
    def _next_packet(raw: bytes, pos: int) -> bytes:
        """The bytes of the packet at ``pos`` by its length field (the gate checks its header); PacketError
        as ``read_header`` gives it when the datagram ends before that length."""
        if len(raw) - pos >= PRIMARY_HEADER_BYTES:
            end = pos + PRIMARY_HEADER_BYTES + 1 + int.from_bytes(raw[pos + 4:pos + 6], "big")
            if end <= len(raw):
                return raw if pos == 0 and end == len(raw) else raw[pos:end]
        hdr, _ = read_header(raw[pos:])                    # raises: too short for its length field
        return raw[pos:pos + hdr.packet_len]

    def apply(self, p: Packet) -> None:
        """Apply one decoded packet to the models."""
        if not p.bench_only:
            self._check_session(p)
        handler = getattr(self, f"_on_{p.name}", None)
        if handler is not None:
            handler(p)
        if not p.bench_only:
            self.alarms.on_telemetry(p.t_s, self.now())
            self.limits.on_packet(p, self.now())
        for listener in self.listeners:
            listener(p)

    @property
    def session(self) -> int:
        """The session shown (1, then one more at each rover restart)."""
        return 1 + len(self.sessions)

    def _check_session(self, p: Packet) -> None:
        """A rover packet: a new boot id, or onboard time going back, starts a new session first."""
        reason = ""
        boot = p.values.get("boot_id") if p.name == "status" else None
        if boot is not None:
            if self.boot_id is not None and boot != self.boot_id:
                reason = f"new boot id {boot} (was {self.boot_id})"
            self.boot_id = int(boot)
        t, last = p.t_s, self._last_t_by_kind.get(p.name, math.nan)
        if not reason and math.isfinite(t) and math.isfinite(last) and t < last - RESTART_BACK_S:
            reason = f"onboard time went back from {last:.2f} to {t:.2f} s ({p.name})"
        if reason:
            self.new_session(reason, t)
            self._last_t_by_kind = {}
        if math.isfinite(t):
            self._last_t_by_kind[p.name] = t
            self._last_rover_t = t if reason or not math.isfinite(self._last_rover_t) else max(
                self._last_rover_t, t)

    def new_session(self, reason: str, first_t_s: float) -> None:
        """The rover restarted: the displays start again (plots, level clock, trend, terrain, alarms on the
        panel); the alarm history, the command log and the link counters go on, with a marker."""
        self.sessions.append({"session": self.session + 1, "reason": reason, "rx_s": self.now(),
                              "last_t_s": self._last_rover_t, "first_t_s": first_t_s})
        self.store.clear()
        self.level = LevelClock()
        self.terrain = TerrainModel()
        self.health, self.status = {}, {}
        self._sums = (-1, 0.0, 0.0)
        self.alarms.restart(f"session {self.session}: {reason}", self.now())
        self.limits.reset()

    def tick(self) -> None:
        """Advance the operator's clock (shelves expire, the stale flag rises, the packet age is judged)."""
        self.alarms.tick(self.now())
        self.limits.tick(self.now())

    # --- the rover's kinds --------------------------------------------------------------------
    def _on_estimator_state(self, p: Packet) -> None:
        v, level = p.values, _level(p, "alarm_level")
        last_index, est, cmd = self._sums
        if v["line_index"] <= last_index:         # a new run (or the rover restarted): sums from zero
            est = cmd = 0.0
        d = float(v["travel_m"])
        est += d if v["travel_valid"] and math.isfinite(d) else 0.0
        cmd += float(v["travel_cmd_m"]) if math.isfinite(v["travel_cmd_m"]) else 0.0
        self._sums = (v["line_index"], est, cmd)
        self.store.append("state", p.t_s, ROVER, **{k: float(v[k]) for k in ROVER_CHANNELS["state"][:8]},
                          travel_sum_m=est, travel_cmd_sum_m=cmd)
        self.level.update(p.t_s, level)
        self.alarms.on_level(p.t_s, level, float(v["slip"]), self.now())

    def _on_alarm_event(self, p: Packet) -> None:
        v, level = p.values, _level(p, "level")
        self.store.append("alarm", p.t_s, level=v["level"], value=v["value"], threshold=v["threshold"],
                          sigma=v["sigma"])
        self.level.update(p.t_s, level)
        self.alarms.on_event(p.t_s, level, float(v["value"]), float(v["threshold"]),
                             float(v["sigma"]), self.now(), rover_id=int(v["alarm_id"]))

    def _on_attitude(self, p: Packet) -> None:
        self.store.append("attitude", p.t_s, ROVER, **{k: float(p[k]) for k in ROVER_CHANNELS["attitude"]})
        self.terrain.add_position(float(p["x_m"]), float(p["y_m"]))

    def _on_scan_lines(self, p: Packet) -> None:
        v = p.values
        rejected = v["rejected_outside_sweeps"] + v["rejected_dropped"] + v["rejected_scanning_off"]
        self.store.append("lines", p.t_s, received=v["received"], accepted=v["accepted"],
                          processed=v["processed"], rejected=rejected, lost=v["lost"])
        self.last_reject_reason = v["last_reject_reason"]

    def _on_reconstruction_tile(self, p: Packet) -> None:
        try:
            self.terrain.add_tile(p["tile_ix"], p["tile_iy"], float(p["cell_m"]), p["heights_mm"])
        except ValueError as exc:
            raise Unusable("bad_tile", str(exc)) from exc

    def _on_scan_profile(self, p: Packet) -> None:
        self.terrain.set_profile(p["n_points"], p["x_mm"], p["y_mm"], p["z_mm"])

    def _on_device_health(self, p: Packet) -> None:
        self.health = {"t_s": p.t_s, **p.values}

    def _on_status(self, p: Packet) -> None:
        self.status = {"t_s": p.t_s, "rx_s": self.now(), **p.values}

    def _on_alarm_acks(self, p: Packet) -> None:
        """What the rover holds acknowledged (from any tool): shown acknowledged here too."""
        self.alarms.on_rover_acks(set(acked_ids(p.values)), self.now())

    def _on_command_reply(self, p: Packet) -> None:
        apid = p["command_apid"]
        kind = BY_APID[apid].name if apid in BY_APID else f"apid 0x{apid:03X}"
        self.commands.replies.append({"t_s": p.t_s, "command": kind, "cmd_seq": p["cmd_seq"],
                                      "accepted": bool(p["accepted"]),
                                      "reason": REJECT_REASONS.get(p["reason"], str(p["reason"])),
                                      "detail": p["detail"], "rejected_total": p["rejected_total"]})

    # --- the bench's kinds (kept apart) -------------------------------------------------------
    def _on_sim_truth(self, p: Packet) -> None:
        self.store.append("truth", p.t_s, origin=BENCH, **{k: float(p[k]) for k in BENCH_CHANNELS["truth"]})

    def _on_scenario_progress(self, p: Packet) -> None:
        s = self.scenario
        if p["scenario"] != s.scenario:
            s.verdict, s.criteria = None, {}
        s.scenario, s.elapsed_s, s.duration_s = p["scenario"], float(p["elapsed_s"]), float(p["duration_s"])
        s.state = SCENARIO_STATES.get(p["state"], f"state {p['state']}")

    def _on_scenario_verdict(self, p: Packet) -> None:
        self.scenario.scenario = p["scenario"]
        self.scenario.verdict = {"scenario": p["scenario"], "passed": bool(p["passed"]),
                                 "criteria": p["criteria"], "failed": p["failed"], "t_s": p.t_s}

    def _on_scenario_criterion(self, p: Packet) -> None:
        measured = float(p["measured"])
        self.scenario.criteria[int(p["index"])] = {"text": p["text"], "passed": bool(p["passed"]),
                                                   "measured": measured if math.isfinite(measured) else None}

    # --- views ------------------------------------------------------------------------------
    def level_name(self) -> str:
        """The current stuck-risk level's name."""
        return LEVELS.get(self.level.level, f"level-{self.level.level}")


def _kind_of(raw: bytes) -> str:
    """The kind named by a damaged packet's apid (when its header is there), else 'unreadable'."""
    if len(raw) < PRIMARY_HEADER_BYTES:
        return UNREADABLE
    apid = ((raw[0] & 0x07) << 8) | raw[1]
    return BY_APID[apid].name if apid in BY_APID else f"unknown apid 0x{apid:03X}"
