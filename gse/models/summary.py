"""The headless summary (plain Python): what the tool showed, as JSON-ready data."""

from __future__ import annotations

import math
from typing import Any

from estimator.protocols.telemetry import LEVELS
from gse.models.alarm_history import utc_text
from gse.models.alarms import SLIP, Alarm
from gse.models.ground import GroundModel
from gse.models.onboard_utc import utc_of


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def level_duration(ground: GroundModel) -> tuple[float, float]:
    """(onboard time the current level was entered, seconds in it): the current level's alarm's own
    since time and persistence when it has one (the alarm table's numbers), else the level clock's."""
    lvl = ground.level
    alarm = ground.alarms.alarms.get((ground.alarms.source, lvl.level))
    if lvl.level > 0 and alarm is not None and alarm.active:
        return alarm.since_t_s, alarm.persistence_s()
    return lvl.entered_t_s, lvl.since_s()


def raised_utc(ground: GroundModel) -> dict[int, str]:
    """The UTC of each occurrence's latest raise, from the history (the alarm table's "since (UTC)")."""
    return {e.occurrence: e.utc for e in ground.alarms.history.filter(events=("raised",))}


def _shown(a: Alarm, since_utc: dict[int, str]) -> dict[str, Any]:
    """An alarm on the panel: level, state, value, limit, since when (onboard time and UTC), for how long."""
    return {"level": a.level, "name": a.name, "state": a.state.value, "value": a.value,
            "threshold": a.threshold, "since_t_s": a.since_t_s, "since_utc": since_utc.get(a.occurrence, ""),
            "acknowledged": a.acked, "persistence_s": a.persistence_s(), "count": a.count}


def build_summary(ground: GroundModel, recording: dict[str, Any] | None = None) -> dict[str, Any]:
    """Packets by kind, every alarm (level, value, threshold, onboard time and UTC, state), last verdict,
    damage. UTCs: an alarm's, when the tool saw it (the history's); a level change's or the risk's, the UTC
    of its onboard time (gse.models.onboard_utc)."""
    live = ground.scenario
    verdict = None
    if live.verdict is not None:
        verdict = {**live.verdict, "criteria_judged": [
            {"index": i, **c} for i, c in sorted(live.criteria.items())]}
    state = ground.store.rover["state"]
    ch = ground.store.rover["alarm"]
    columns = zip(ch.t(), *(ch.column(n) for n in ("level", "value", "threshold", "sigma")), strict=True)
    changes = [{"t_s": float(t), "utc": utc_text(utc_of(ground, float(t))), "level": int(lv),
                "name": LEVELS.get(int(lv), str(int(lv))), "value": float(v), "threshold": float(thr),
                "sigma": float(sg)} for t, lv, v, thr, sg in columns]
    since_utc = raised_utc(ground)
    since_t_s, duration_s = level_duration(ground)
    summary = {
        "recording": recording or {},
        "damaged": bool((recording or {}).get("damaged", False)),
        "packets": ground.counters.to_dict(),
        "alarms": ground.alarms.raised_summary(),
        "level_changes": changes,
        "alarms_shown": [{**_shown(a, since_utc), "rover_id": a.rover_id}
                         for a in ground.alarms.shown() if a.source == SLIP],
        "limits": {"file": ground.limit_set.source, "names": [lim.name for lim in ground.limit_set.limits],
                   "raised": [r for r in ground.alarms.raised_summary(None) if r["source"] != SLIP],
                   "shown": [{"source": a.source, **_shown(a, since_utc)}
                             for a in ground.alarms.shown() if a.source != SLIP]},
        "stuck_risk": {"level": ground.level.level, "name": ground.level_name(), "since_t_s": since_t_s,
                       "since_utc": utc_text(utc_of(ground, since_t_s)), "duration_s": duration_s},
        "session": ground.session,
        "sessions": ground.sessions,
        "status": ground.status,
        "health": ground.health,
        "last_verdict": verdict,
        "stale": ground.alarms.stale,
        "onboard_time_s": [float(state.t()[0]), float(state.t()[-1])] if len(state) else None,
        "commands": {"sent": ground.commands.sent, "replies": ground.commands.replies},
    }
    cleaned: dict[str, Any] = _clean(summary)
    return cleaned
