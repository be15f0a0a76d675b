"""The tilt chosen for the slip: the moving nod narrowed to the near ground while the stuck risk is high.

The paper leaves open the trade between the map's coverage and the slip's accuracy (its section 5.4: the
travel error grows with the tilt angle, the ground farther and the reference map coarser there).
``TiltSchedule`` decides, from the slip stage's alarm changes in device time, which nod the controller plays:
the plan's (wide: the map ahead) or the config's near range (narrow: the slip). It narrows at the first line
whose level is at ``narrow_at`` or above, and widens at the first line at which the level has stayed below
it for ``widen_after_s`` and the narrow nod has lasted ``min_hold_s``: a level flickering about its threshold
keeps the nod narrow, so the tilt does not chatter. Each change is kept (``changes``) for the summary.
Config: ``[tilt_schedule]`` (estimator.onboard.config.TiltScheduleConfig); why 20..35 deg: docs/onboard.md.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from estimator.onboard.config import TiltScheduleConfig
from estimator.slip.alarms import Alarm, Level

NodRange = tuple[float, float]
"""A nod's (start_deg, end_deg)."""


@dataclass(frozen=True)
class ScheduleChange:
    """The nod narrowed or widened at the line of device time t_s, with the stuck-risk level then;
    ``commanded_s``: the newest tilt status's device time when the tilt was told (the slip stage's lag
    behind its lines is the difference: the reference map's build, a backlog)."""

    t_s: float
    narrow: bool
    level: Level
    commanded_s: float = math.nan


class TiltSchedule:
    """Which nod the moving part plays, from the stuck-risk level of each slip record (device time)."""

    def __init__(self, config: TiltScheduleConfig, wide: NodRange) -> None:
        self.config = config
        self.wide = wide
        self.near: NodRange = (config.near_start_deg, config.near_end_deg)
        self.from_level = Level[config.narrow_at.upper()]
        self.level = Level.NONE
        self.narrow = False
        self.changes: list[ScheduleChange] = []
        self._narrowed_s = -math.inf
        self._below_since_s: float | None = None

    @property
    def nod(self) -> NodRange:
        """The nod to play now."""
        return self.near if self.narrow else self.wide

    def update(self, t_s: float, alarms: Iterable[Alarm], now_s: float = math.nan) -> NodRange | None:
        """One slip record: its device time and the alarm changes it raised, ``now_s`` the newest tilt
        status's device time; the new nod if it changes."""
        for alarm in alarms:
            self.level = alarm.level
        if self.level >= self.from_level:
            self._below_since_s = None
            return None if self.narrow else self._change(t_s, True, now_s)
        if self._below_since_s is None:
            self._below_since_s = t_s
        cfg = self.config
        calm = t_s - self._below_since_s >= cfg.widen_after_s - 1e-9
        held = t_s - self._narrowed_s >= cfg.min_hold_s - 1e-9
        return self._change(t_s, False, now_s) if self.narrow and calm and held else None

    def _change(self, t_s: float, narrow: bool, now_s: float) -> NodRange:
        self.narrow = narrow
        if narrow:
            self._narrowed_s = t_s
        self.changes.append(ScheduleChange(t_s, narrow, self.level, now_s))
        return self.nod

    def reset(self, t_s: float) -> None:
        """A new reference map at device time t_s: the plan's nod again, no level (the changes are kept)."""
        if self.narrow:
            self.changes.append(ScheduleChange(t_s, False, self.level, t_s))
        self.level, self.narrow = Level.NONE, False
        self._narrowed_s, self._below_since_s = -math.inf, None

    def narrow_s(self, end_s: float) -> float:
        """Device seconds the nod was narrow up to end_s."""
        total, since = 0.0, None
        for change in self.changes:
            if change.narrow and since is None:
                since = change.t_s
            elif not change.narrow and since is not None:
                total, since = total + change.t_s - since, None
        return total + (max(0.0, end_s - since) if since is not None else 0.0)

    def summary(self) -> dict[str, Any]:
        """For summary.json: the near and wide nods and every change (line time, narrow, level name, the
        device time the tilt was told)."""
        return {"near_deg": list(self.near), "wide_deg": list(self.wide), "narrow_at": self.config.narrow_at,
                "changes": [{"t_s": c.t_s, "narrow": c.narrow, "level": c.level.name.lower(),
                             "commanded_s": c.commanded_s} for c in self.changes]}
