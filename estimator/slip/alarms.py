"""Stuck-risk alarms on the slip ratio: caution, warning, stuck; debounced, device time only."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from estimator.protocols.telemetry.definitions import LEVEL_THRESHOLDS
from estimator.validation import Problem, Validated, number


class Level(IntEnum):
    """Stuck-risk levels, ordered."""

    NONE = 0
    CAUTION = 1
    WARNING = 2
    STUCK = 3


@dataclass(frozen=True)
class AlarmConfig(Validated):
    """Thresholds on the slip ratio, persistence before raising/clearing, the clearing hysteresis, the
    evidence each level needs, and the slip filter the alarms judge.

    The alarms judge a slip filter of their own (estimator.slip.travel.SlipWatch): the reported filter's
    settings with ``slip_rate_tau_s`` and ``slip_accel_noise`` in place of its own. Its rate decays, so a
    rate learnt on a rise does not carry the slip past a peak or a step into a false alarm, at the cost
    of a lag on ramps that the reported slip, tuned for tracking, does not pay (docs/slip.md, "Stuck-risk
    alarms"). With the reported filter's two values the alarms judge the reported slip itself.
    """

    caution: float = number(LEVEL_THRESHOLDS[1], 0.0, 1.0, doc="slip ratio that raises caution")
    warning: float = number(LEVEL_THRESHOLDS[2], 0.0, 1.0, doc="slip ratio that raises warning")
    stuck: float = number(LEVEL_THRESHOLDS[3], 0.0, 1.0, doc="slip ratio that raises stuck")
    persist_s: float = number(0.3, 0.0, 60.0, doc="how long a level must hold before it is raised")
    clear_persist_s: float = number(0.5, 0.0, 60.0, doc="how long below a level before it clears")
    hysteresis: float = number(0.05, 0.0, 1.0, doc="a level clears below its threshold less this")
    rise_max_sigma: float = number(0.15, 0.0, None, lo_open=True,
                                   doc="a level rises only while the slip's std is at most this")
    rise_sigmas: float = number(0.0, 0.0, 10.0, doc="a level rises when slip - this many std passes it")
    caution_sigmas: float = number(0.0, 0.0, 10.0,
                                   doc="caution rises only when slip - this many honest std passes it")
    warning_sigmas: float = number(0.1, 0.0, 10.0,
                                   doc="warning rises only when slip - this many honest std passes it")
    stuck_sigmas: float = number(0.25, 0.0, 10.0,
                                 doc="stuck rises only when slip - this many honest std passes it")
    slip_rate_tau_s: float = number(6.0, 0.0, None,
                                    doc="the alarms' own slip filter: its slip rate decays with this time "
                                        "constant (s; 0: a random walk, as the reported filter's)")
    slip_accel_noise: float = number(0.02, 0.0, None, lo_open=True,
                                     doc="the alarms' own slip filter: white noise on its slip rate "
                                         "(1/s^1.5)")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The thresholds increase strictly, and the hysteresis stays below caution."""
        c, w, s = values["caution"], values["warning"], values["stuck"]
        if not c < w < s:
            return [("warning", f"caution={c!r}, warning={w!r}, stuck={s!r}: the thresholds must increase "
                                "strictly")]
        if values["hysteresis"] >= c:
            return [("hysteresis", f"{values['hysteresis']!r}: must be below caution ({c!r})")]
        return []

    def threshold(self, level: Level) -> float:
        """Raising threshold of a level."""
        return {Level.CAUTION: self.caution, Level.WARNING: self.warning, Level.STUCK: self.stuck}[level]

    def evidence_sigmas(self, level: Level) -> float:
        """How many honest std the slip must clear a level's threshold by before it rises."""
        return {Level.CAUTION: self.caution_sigmas, Level.WARNING: self.warning_sigmas,
                Level.STUCK: self.stuck_sigmas}[level]


@dataclass(frozen=True)
class Alarm:
    """A change of stuck-risk level: the value that caused it and the threshold it crossed."""

    t_s: float
    level: Level
    value: float
    threshold: float
    sigma: float


class StuckAlarm:
    """Debounced levels: rise after the condition held persist_s, fall after clear_persist_s.

    The hysteresis band works both ways: once the value has reached a threshold, dips that stay within
    threshold - hysteresis do not restart the rise's persistence (noise about a slip just above the
    threshold would otherwise delay the alarm without bound), and the clear needs the value below it.

    A level with evidence sigmas k > 0 (``caution_sigmas`` ..., all 0 by default) rises only where the
    evidence clears it: the unclamped slip less k honest std (the filter's own widened by its disagreement
    with the recent lines, SlipEstimate.evidence_sigma) at or above the threshold, when the persistence
    starts and again when the level rises. An estimate that overshoots the lines, or a wide band, raises
    no such level.
    """

    def __init__(self, config: AlarmConfig | None = None) -> None:
        self.config = config or AlarmConfig()
        self.level = Level.NONE
        self._since: dict[Level, float] = {}
        self._below_since: dict[Level, float] = {}

    def undefined(self) -> None:
        """The slip is not defined (the wheels stand): a rise in progress starts again once it is, so a
        count begun before a stand does not complete on the first estimate after it (the prior's std)."""
        self._since.clear()

    def update(self, t_s: float, value: float, sigma: float = math.nan,
               evidence: tuple[float, float] | None = None) -> list[Alarm]:
        """Feed one slip value at device time t_s with the filter's own std, and maybe the evidence (the
        unclamped slip and its honest std, which adds the filter's lag); returns the level changes it caused
        (maybe none)."""
        if not math.isfinite(value):
            return []
        cfg = self.config
        events = []
        sure = not sigma > cfg.rise_max_sigma
        low = value - cfg.rise_sigmas * sigma if math.isfinite(sigma) else value
        raw, honest = evidence if evidence and all(map(math.isfinite, evidence)) else (value, 0.0)
        evident = {}
        for lvl in (Level.CAUTION, Level.WARNING, Level.STUCK):
            thr = cfg.threshold(lvl)
            k = cfg.evidence_sigmas(lvl)
            evident[lvl] = k == 0 or raw - k * honest >= thr  # the evidence clears it (see the class)
            if sure and low >= thr and evident[lvl]:
                self._since.setdefault(lvl, t_s)
            elif value < thr - cfg.hysteresis:
                self._since.pop(lvl, None)  # a dip inside the hysteresis band does not restart the count
            if value < thr - cfg.hysteresis:
                self._below_since.setdefault(lvl, t_s)
            else:
                self._below_since.pop(lvl, None)
        raised = [lvl for lvl, t0 in self._since.items()
                  if t_s - t0 >= cfg.persist_s and lvl > self.level and evident[lvl]]
        if raised:
            self.level = max(raised)
            events.append(Alarm(t_s, self.level, value, cfg.threshold(self.level), sigma))
            return events
        while self.level > Level.NONE:
            t0 = self._below_since.get(self.level)
            if t0 is None or t_s - t0 < cfg.clear_persist_s:
                break
            cleared = self.level
            self.level = Level(self.level - 1)
            events.append(Alarm(t_s, self.level, value, cfg.threshold(cleared) - cfg.hysteresis, sigma))
        return events
