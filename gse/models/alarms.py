"""The alarm model (plain Python): ISA-18.2 states, as Yamcs follows them, for the stuck-risk alarms.

One alarm per level of the slip source (caution, warning, stuck). The onboard program's alarm
events drive the process condition: an event at level L puts every level <= L in alarm and
takes every level above L out of it. The operator's actions (acknowledge, shelve) drive the rest:

    NORMAL      not in alarm, acknowledged (kept only in the history)
    UNACK       in alarm, not acknowledged
    ACKED       in alarm, acknowledged
    RTN_UNACK   returned to normal, not yet acknowledged (the latch: it stays until acknowledged)
    SHELVED     hidden by the operator until an expiry; it comes back in its underlying state
    SUPPRESSED  suppressed by design: a lower level while a higher level of the same source is in
                alarm and shown (the stuck alarm says more than the caution under it)

Times: ``t_s`` is the onboard time the rover stamped; ``now_s`` is the operator's clock (wall, or
the replay's play clock), used only for shelving expiry and the stale flag.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from estimator.validation import check_number, checked
from gse.models.alarm_history import AlarmHistory, HistoryEntry


def _positive(value: object) -> float:
    """A finite number > 0 (a time span in seconds)."""
    return check_number(value, 0.0, None, lo_open=True)

LEVEL_NAMES = {1: "caution", 2: "warning", 3: "stuck"}
"""The onboard stuck-risk levels (0 is none), by number as the rover sends them."""
LIMIT_LEVEL_NAMES = {1: "caution", 2: "warning", 3: "critical"}
"""The levels of a ground limit (gse/models/limits.py), whose alarm's source is the limit's name."""
SLIP = "slip"
"""The source of the rover's own stuck-risk alarms (alarm_event); every other source is a ground limit."""
IMPLIED = "implied by a higher level"
"""History note of a level raised because the rover jumped past it (no event of its own)."""
ON_ROVER = "acknowledged on the rover (another tool)"
"""History note of an acknowledgement this tool learnt from the rover's alarm_acks packet."""


class AlarmState(Enum):
    """ISA-18.2 alarm states."""

    NORMAL = "normal"
    UNACK = "unacknowledged"
    ACKED = "acknowledged"
    RTN_UNACK = "returned-to-normal-unacknowledged"
    SHELVED = "shelved"
    SUPPRESSED = "suppressed"


@dataclass
class Alarm:
    """One alarm (a source and a level) with what the rover said when it was raised."""

    source: str
    level: int
    value: float
    threshold: float
    sigma: float
    since_t_s: float
    first_t_s: float
    active: bool = True
    acked: bool = False
    cleared_t_s: float | None = None
    count: int = 1
    shelved_until_s: float | None = None
    suppressed: bool = False
    last_t_s: float = math.nan
    occurrence: int = 0
    rover_id: int | None = None

    @property
    def key(self) -> tuple[str, int]:
        """(source, level): the alarm's identity."""
        return (self.source, self.level)

    @property
    def name(self) -> str:
        """The level's name (caution, warning, stuck, or level-N); a limit's alarm: 'pitch warning'."""
        if self.source != SLIP:
            return f"{self.source} {LIMIT_LEVEL_NAMES.get(self.level, f'level-{self.level}')}"
        return LEVEL_NAMES.get(self.level, f"level-{self.level}")

    @property
    def state(self) -> AlarmState:
        """The ISA-18.2 state."""
        if self.shelved_until_s is not None:
            return AlarmState.SHELVED
        if self.suppressed:
            return AlarmState.SUPPRESSED
        if self.active:
            return AlarmState.ACKED if self.acked else AlarmState.UNACK
        return AlarmState.NORMAL if self.acked else AlarmState.RTN_UNACK

    def state_text(self) -> str:
        """The state as the panel shows it: a shelved or suppressed alarm says whether it was acknowledged
        (acknowledged and suppressed are two facts, shown apart)."""
        state = self.state
        if state in (AlarmState.SHELVED, AlarmState.SUPPRESSED):
            return f"{state.value}, {'acknowledged' if self.acked else 'unacknowledged'}"
        return str(state.value)

    def persistence_s(self) -> float:
        """How long (onboard time) the condition has held: to its clearing, or to the latest telemetry."""
        end = self.cleared_t_s if self.cleared_t_s is not None else self.last_t_s
        return max(0.0, end - self.since_t_s) if math.isfinite(end) else 0.0

    def text(self) -> str:
        """One line for the operator, naming the value and the violated threshold."""
        beyond = ">=" if self.source == SLIP else "beyond"
        return (f"{self.name.upper()}: {self.source} {self.value:.3f} {beyond} {self.threshold:.3f} "
                f"(sigma {self.sigma:.3f}) since t={self.since_t_s:.2f} s")


@dataclass
class AlarmModel:
    """The set of alarms, the operator's actions on them, the stale flag and the history."""

    stale_after_s: float = 2.0
    suppress_lower: bool = True
    source: str = "slip"
    alarms: dict[tuple[str, int], Alarm] = field(default_factory=dict)
    history: AlarmHistory = field(default_factory=AlarmHistory)
    stale: bool = False
    last_rx_s: float | None = None
    last_t_s: float = math.nan
    thresholds: dict[int, float] = field(default_factory=dict)
    limit_thresholds: dict[str, dict[int, float]] = field(default_factory=dict)
    """Each ground limit's thresholds by level, as its alarms were raised (gse/models/limits.py)."""
    every: list[Alarm] = field(default_factory=list)
    occurrences: int = 0
    utc: Callable[[], float] = time.time
    """UTC now (epoch s) for the history: the wall clock live; a replay gives the recording's capture time."""

    def __post_init__(self) -> None:
        self.stale_after_s = checked("AlarmModel", "stale_after_s", self.stale_after_s, _positive)

    # --- the rover's side -------------------------------------------------------------------
    def on_event(self, t_s: float, level: int, value: float, threshold: float, sigma: float,
                 now_s: float, rover_id: int | None = None, source: str | None = None) -> None:
        """An onboard alarm event: the stuck-risk level became ``level`` at onboard time ``t_s``.

        ``rover_id`` is the rover's number of the change (what an acknowledgement names); the levels it
        raised (the ones jumped past too) carry it. ``source``: a ground limit's name (its levels are
        judged by the limit, gse/models/limits.py); the rover's slip alarms by default.
        """
        src = self._enter(t_s, level, value, now_s, source)
        current = self.alarms.get((src, level))
        if level > 0 and not (current is not None and current.active):
            for alarm in self._raise(t_s, level, value, threshold, sigma, src):
                alarm.rover_id = rover_id
        self._update_suppression(t_s)

    def on_level(self, t_s: float, level: int, value: float, now_s: float, source: str | None = None) -> None:
        """The level in a state packet: clears alarms above it (an event lost on the link); a limit's
        level now (``source``), judged on each sample of its channel."""
        self._enter(t_s, level, value, now_s, source)
        self._update_suppression(t_s)

    def _enter(self, t_s: float, level: int, value: float, now_s: float, source: str | None) -> str:
        """What a level from a source does first: the rover's telemetry clock (its own alarms only), the
        source judged up to ``t_s``, the alarms above ``level`` cleared; the source's name."""
        src = self.source if source is None else source
        if source is None:
            self.on_telemetry(t_s, now_s)
        self._judged_to(t_s, src)
        for lvl in list(self._levels_above(level, src)):
            self._clear(self.alarms[(src, lvl)], t_s, value)
        return src

    def on_rover_acks(self, rover_ids: set[int], now_s: float) -> list[tuple[str, int]]:
        """The rover holds these alarm changes acknowledged (alarm_acks, from any tool): each alarm raised
        by one of them is acknowledged here too; returns their keys."""
        keys = [k for k, a in self.alarms.items() if not a.acked and a.rover_id in rover_ids]
        for key in keys:
            self.acknowledge(key, now_s, note=ON_ROVER)
        return keys

    def on_telemetry(self, t_s: float, now_s: float) -> None:
        """Any packet from the rover arrived: it is fresh again."""
        self.last_rx_s = now_s
        if math.isfinite(t_s):
            self.last_t_s = t_s
        if self.stale:
            self.stale = False
            self._log("fresh", None, self.last_t_s, now_s)

    def _judged_to(self, t_s: float, source: str) -> None:
        """The level is known at onboard time t_s (a state packet or an event; a limit's sample): the
        persistence of the source's alarms runs to it. Other packets (the counters, stamped with the bus
        time ahead of the lines) do not move it."""
        if math.isfinite(t_s):
            for alarm in self.alarms.values():
                if alarm.source != source:
                    continue
                alarm.last_t_s = max(alarm.last_t_s, t_s) if math.isfinite(alarm.last_t_s) else t_s

    def restart(self, note: str, now_s: float) -> None:
        """The rover restarted (a new session): every alarm on the panel ends there, into the history
        (an active one cleared at its last onboard time), and the panel starts empty."""
        self._log("restart", None, self.last_t_s, now_s, note=note)
        for alarm in list(self.alarms.values()):
            if alarm.active:
                alarm.active, alarm.cleared_t_s = False, alarm.last_t_s
                self._log("cleared", alarm, alarm.last_t_s, now_s, note="rover restarted")
        self.alarms.clear()
        self.last_t_s = math.nan

    def _levels_above(self, level: int, source: str) -> list[int]:
        return sorted(lvl for (src, lvl), a in self.alarms.items()
                      if src == source and lvl > level and a.active)

    def _raise(self, t_s: float, level: int, value: float, threshold: float, sigma: float,
               source: str) -> list[Alarm]:
        """Raise ``level`` and every level under it not in alarm; returns the alarms raised."""
        thresholds = (self.thresholds if source == self.source
                      else self.limit_thresholds.setdefault(source, {}))
        if math.isfinite(threshold):
            thresholds[level] = threshold
        raised = []
        for lvl in range(1, level + 1):
            alarm = self.alarms.get((source, lvl))
            if alarm is not None and alarm.active:
                continue
            # A jump past lower levels puts them in alarm too, with the value that crossed them.
            thr = threshold if lvl == level else thresholds.get(lvl, math.nan)
            raised.append(self._raise_one(t_s, lvl, value, thr, sigma, note="" if lvl == level else IMPLIED,
                                          source=source))
        return raised

    def _raise_one(self, t_s: float, level: int, value: float, threshold: float, sigma: float,
                   note: str = "", source: str = SLIP) -> Alarm:
        alarm = self.alarms.get((source, level))
        if alarm is None:
            self.occurrences += 1
            alarm = Alarm(source, level, value, threshold, sigma, since_t_s=t_s, first_t_s=t_s,
                          last_t_s=t_s, occurrence=self.occurrences)
            self.alarms[alarm.key] = alarm
            self.every.append(alarm)
        else:  # re-raised while latched or shelved: the same alarm, counted again
            alarm.value, alarm.threshold, alarm.sigma, alarm.since_t_s = value, threshold, sigma, t_s
            alarm.active, alarm.acked, alarm.cleared_t_s, alarm.last_t_s = True, False, None, t_s
            alarm.count += 1
        self._log("raised", alarm, t_s, self.last_rx_s, note=note)
        return alarm

    def _clear(self, alarm: Alarm, t_s: float, value: float) -> None:
        alarm.active = False
        alarm.cleared_t_s = t_s
        self._log("cleared", alarm, t_s, self.last_rx_s, value=value)
        self._drop_if_normal(alarm)

    def _update_suppression(self, t_s: float) -> None:
        if not self.suppress_lower:
            return
        top: dict[str, int] = {}
        for (src, lvl), a in self.alarms.items():
            if a.active and a.shelved_until_s is None:
                top[src] = max(top.get(src, 0), lvl)
        for alarm in list(self.alarms.values()):
            was = alarm.suppressed
            alarm.suppressed = alarm.active and alarm.level < top.get(alarm.source, 0)
            if was != alarm.suppressed:
                self._log("suppressed" if alarm.suppressed else "unsuppressed", alarm, t_s, self.last_rx_s)
            self._drop_if_normal(alarm)

    # --- the operator's side ----------------------------------------------------------------
    def acknowledge(self, key: tuple[str, int], now_s: float, note: str = "") -> bool:
        """Acknowledge one alarm; True when it was unacknowledged (then the ack goes up to the rover)."""
        alarm = self.alarms.get(key)
        if alarm is None or alarm.acked:
            return False
        alarm.acked = True
        self._log("acknowledged", alarm, self.last_t_s, now_s, note=note)
        self._drop_if_normal(alarm)
        return True

    def acknowledge_all(self, now_s: float) -> list[tuple[str, int]]:
        """Acknowledge every unacknowledged alarm (shelved ones stay shelved); returns their keys."""
        keys = [k for k, a in self.alarms.items() if not a.acked and a.shelved_until_s is None]
        return [k for k in keys if self.acknowledge(k, now_s)]

    def shelve(self, key: tuple[str, int], duration_s: float, now_s: float) -> None:
        """Shelve an alarm for duration_s of the operator's clock."""
        duration_s = checked("shelve", "duration_s", duration_s, _positive)
        alarm = self.alarms.get(key)
        if alarm is None:
            raise KeyError(f"no alarm {key!r}; alarms are {sorted(self.alarms)}")
        alarm.shelved_until_s = now_s + duration_s
        self._log("shelved", alarm, self.last_t_s, now_s)
        self._update_suppression(self.last_t_s)

    def unshelve(self, key: tuple[str, int], now_s: float, reason: str = "unshelved") -> None:
        """Take an alarm off the shelf: it shows its underlying state again."""
        alarm = self.alarms.get(key)
        if alarm is None or alarm.shelved_until_s is None:
            return
        alarm.shelved_until_s = None
        self._log(reason, alarm, self.last_t_s, now_s)
        self._update_suppression(self.last_t_s)
        self._drop_if_normal(alarm)

    def tick(self, now_s: float) -> None:
        """Advance the operator's clock: shelves expire, and the stale flag rises after stale_after_s."""
        for key, alarm in list(self.alarms.items()):
            if alarm.shelved_until_s is not None and now_s >= alarm.shelved_until_s:
                self.unshelve(key, now_s, reason="shelf expired")
        if self.last_rx_s is not None and not self.stale and now_s - self.last_rx_s > self.stale_after_s:
            self.stale = True
            self._log("stale", None, self.last_t_s, now_s)

    # --- views ------------------------------------------------------------------------------
    def current(self, key: tuple[str, int]) -> Alarm | None:
        """The alarm's current occurrence: the one on the panel, else (acknowledged to normal just now)
        the latest raised under that key; never an older occurrence."""
        alarm = self.alarms.get(key)
        if alarm is not None:
            return alarm
        return next((a for a in reversed(self.every) if a.key == key), None)

    def shown(self) -> list[Alarm]:
        """The alarms on the panel: the rover's slip alarms, then the limits', highest level first (normal
        ones are gone to the history)."""
        return sorted(self.alarms.values(), key=lambda a: (a.source != SLIP, -a.level, a.source))

    def _drop_if_normal(self, alarm: Alarm) -> None:
        if alarm.state is AlarmState.NORMAL:
            self.alarms.pop(alarm.key, None)

    def _log(self, event: str, alarm: Alarm | None, t_s: float, now_s: float | None,
             value: float | None = None, note: str = "") -> None:
        self.history.add(HistoryEntry.of(event, alarm, t_s, now_s, value=value, note=note, utc_s=self.utc()))

    def raised_summary(self, source: str | None = SLIP) -> list[dict[str, Any]]:
        """Every raise of a source (the rover's slip alarms by default; None: every source), in order:
        level, name, value, threshold, sigma, onboard time and UTC, and its state now."""
        by_occurrence = {a.occurrence: a for a in self.every}
        out: list[dict[str, Any]] = []
        for e in self.history.filter(events=("raised",)):
            if source is not None and e.source != source:
                continue
            alarm = by_occurrence.get(e.occurrence)
            out.append({**({} if source == SLIP else {"source": e.source}),
                        "level": e.level, "name": e.name, "t_s": e.t_s, "utc": e.utc, "value": e.value,
                        "threshold": e.threshold, "sigma": e.sigma, "note": e.note,
                        "state": alarm.state.value if alarm is not None else e.state})
        return out
