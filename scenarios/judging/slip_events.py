"""What an operator judges of a slip history: slip error away from jumps, alarm delays, false alarms.

Pure functions of arrays (times, true slip, whether the wheels turn, the estimate, the alarm changes), so
the same definitions judge a bench run and a synthetic history:

- a **jump** of the truth is where it changes faster than ``JUMP_RATE_PER_S`` (a step); a restart of the
  wheels after a stand counts as one too (the slip is undefined while they stand);
- **slip RMSE** over the lines where the wheels turn, after ``settle_s`` and leaving out ``after_jump_s``
  after each jump;
- a **rise** of level L is the truth passing its threshold from below threshold - hysteresis, where the
  wheels turn (a truth high at the drive's start, or raised during a stand, passes when they turn); its
  delay is the time until the alarm level reaches L (negative when it came early, 0 when it was still
  raised from an earlier rise, inf when it never came); a metric is the worst event's delay, 0 for a
  history without such an event;
- a **fall** of level L is the truth dropping below threshold - hysteresis after passing the threshold;
  its delay is the time until the alarm level drops below L (inf when it never does);
- a **false alarm** is an alarm rising to L while the truth stayed below threshold(L) - hysteresis over
  the ``false_window_s`` before it (counted per level and in all);
- the **delays in travel** (``*_delay_m``) are the same rises measured in commanded travel (the truth
  log's ``commanded_m``) instead of time: the wheels' travel from the truth passing the threshold to the
  alarm, negative when it came early (only for a truth that carries its commanded travel).

The truth is the slip the bench imposes (the scenario's profile), except where the rover is blocked: where
the terrain holds it back far beyond the profile (its own slip over ``BLOCKED_WINDOW_S``, from its true
forward travel against the commanded, exceeds the profile by more than ``BLOCKED_MARGIN`` while the
profile stays steady), the truth is the rover's own slip: a stuck alarm then is right, not false.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimator.slip.alarms import Alarm, AlarmConfig, Level

JUMP_RATE_PER_S = 1.0
"""A truth changing faster than this (slip ratio per second) is a jump; ramps of the library are <= 0.2 /s."""
AFTER_JUMP_S = 1.5
"""The slip RMSE leaves out this long after each jump of the truth."""
FALSE_WINDOW_S = 2.0
"""An alarm is false when the truth stayed below its threshold - hysteresis this long before it."""
EARLY_S = 0.5
"""An alarm coming up to this long before the truth passes its threshold belongs to that rise."""
LEVELS = (Level.CAUTION, Level.WARNING, Level.STUCK)
BLOCKED_MARGIN = 0.3
"""The rover's own slip replaces the imposed one where it exceeds it by more than this (a blocked rover)."""
BLOCKED_WINDOW_S = 1.0
"""The rover's own slip is measured over this window (centred), and the profile must be steady over +- it."""


@dataclass(frozen=True)
class Truth:
    """The true slip at a fine rate (the truth log) and whether the wheels turn."""

    t_s: np.ndarray
    slip: np.ndarray
    driving: np.ndarray
    blocked_s: float = 0.0
    """How long the truth is the rover's own slip because the terrain held it (see the module docstring)."""
    commanded_m: np.ndarray | None = None
    """The commanded travel at each truth sample (m), when known: the delays in travel need it."""

    def at(self, t_s: np.ndarray) -> np.ndarray:
        """True slip at the given times."""
        return np.interp(t_s, self.t_s, self.slip)

    def travel_at(self, t_s: float) -> float:
        """Commanded travel at a time (inf at an infinite time; NaN without the commanded travel)."""
        if self.commanded_m is None:
            return math.nan
        return math.inf if math.isinf(t_s) else float(np.interp(t_s, self.t_s, self.commanded_m))

    def driving_at(self, t_s: np.ndarray) -> np.ndarray:
        """Whether the wheels turn at the given times (nearest truth sample)."""
        i = np.clip(np.searchsorted(self.t_s, t_s), 0, len(self.t_s) - 1)
        return self.driving[i]


def truth_from_log(rover: dict, v_min_mps: float = 1e-3) -> Truth:
    """Truth of the 'rover' channel: slip_profile (the rover's own slip where it is blocked, see the module
    docstring), and driving where the commanded travel advances."""
    t = np.asarray(rover["t"], dtype=float)
    cmd = np.asarray(rover["commanded_m"], dtype=float)
    v = np.gradient(cmd, t) if len(t) > 1 else np.zeros_like(t)
    profile, driving = np.asarray(rover["slip_profile"], dtype=float), v >= v_min_mps
    if "forward_m" not in rover or len(t) < 2:
        return Truth(t, profile, driving, commanded_m=cmd)
    slip = blocked_truth(t, profile, np.asarray(rover["forward_m"], dtype=float), cmd, driving)
    held = (slip != profile)[:-1]
    return Truth(t, slip, driving, float(np.diff(t)[held].sum()), cmd)


def own_slip(t_s: np.ndarray, forward_m: np.ndarray, commanded_m: np.ndarray,
             window_s: float = BLOCKED_WINDOW_S) -> np.ndarray:
    """The rover's own slip over a centred window: 1 - true forward travel / commanded travel (NaN where
    the commanded travel advances less than 1 mm in the window)."""
    lo, hi = t_s - 0.5 * window_s, t_s + 0.5 * window_s
    d_cmd = np.interp(hi, t_s, commanded_m) - np.interp(lo, t_s, commanded_m)
    d_fwd = np.interp(hi, t_s, forward_m) - np.interp(lo, t_s, forward_m)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(d_cmd > 1e-3, 1.0 - d_fwd / d_cmd, np.nan)


def blocked_truth(t_s: np.ndarray, profile: np.ndarray, forward_m: np.ndarray, commanded_m: np.ndarray,
                  driving: np.ndarray) -> np.ndarray:
    """The imposed slip, replaced by the rover's own (within [0, 1]) where the rover is blocked: its own
    slip above the profile by more than BLOCKED_MARGIN for at least BLOCKED_WINDOW_S, the wheels turning
    and the profile steady over +- BLOCKED_WINDOW_S."""
    own, w = own_slip(t_s, forward_m, commanded_m), BLOCKED_WINDOW_S
    offsets = (-1.0, -0.5, 0.5, 1.0)
    near = np.stack([np.interp(t_s + k * w, t_s, profile) for k in offsets])
    turns = driving.astype(float)
    turning = np.stack([np.interp(t_s + k * w, t_s, turns) for k in offsets]).min(axis=0) == 1.0
    blocked = turning & driving & (np.abs(near - profile).max(axis=0) < 0.01) & np.isfinite(own)
    blocked &= own - profile > BLOCKED_MARGIN
    out = profile.copy()
    for a, b in _runs(blocked):
        if t_s[b - 1] - t_s[a] < w:
            continue
        out[a:b] = np.clip(own[a:b], 0.0, 1.0)
        stop = b + int(np.argmin(driving[b:])) if not driving[b:].all() else len(t_s)
        if t_s[stop - 1] - t_s[b - 1] <= 1.5 * w:  # blocked up to a stand or the end: held through it
            restart = stop + int(np.argmax(driving[stop:])) if driving[stop:].any() else len(t_s)
            out[b:restart] = out[b - 1]
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) index pairs of the runs of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def settle_start(truth: Truth, move_start_s: float, settle_s: float) -> float:
    """When the slip RMSE starts: settle_s after the wheels first turn in the moving part (a stand at its
    start delays the filter's first look at the motion, and with it the settling)."""
    turning = truth.driving.astype(bool) & (truth.t_s >= move_start_s)
    first = float(truth.t_s[np.argmax(turning)]) if turning.any() else move_start_s
    return max(first, move_start_s) + settle_s


def jump_times(truth: Truth) -> np.ndarray:
    """Times of the truth's jumps (steps) and of the wheels' restarts after a stand."""
    t, s = truth.t_s, truth.slip
    if len(t) < 2:
        return np.empty(0)
    fast = np.abs(np.diff(s)) > JUMP_RATE_PER_S * np.diff(t)
    starts = np.flatnonzero(fast & ~np.r_[False, fast[:-1]]) + 1
    d = truth.driving.astype(bool)
    restarts = np.flatnonzero(d[1:] & ~d[:-1]) + 1
    if not d[0]:
        restarts = restarts[1:]  # the first start of the drive is not a restart (the settle time covers it)
    return np.unique(np.r_[t[starts], t[restarts]])


def judged_lines(t_s: np.ndarray, truth: Truth, start_s: float,
                 after_jump_s: float = AFTER_JUMP_S) -> np.ndarray:
    """The lines a slip estimate is judged on: driving, after start_s, not within after_jump_s of a jump."""
    keep = (t_s >= start_s) & truth.driving_at(t_s)
    for tj in jump_times(truth):
        keep &= ~((t_s >= tj) & (t_s < tj + after_jump_s))
    return keep


def slip_rmse(t_s: np.ndarray, est: np.ndarray, truth: Truth, start_s: float,
              after_jump_s: float = AFTER_JUMP_S) -> float:
    """RMSE of the estimate on driving lines after start_s, leaving out after_jump_s after each jump."""
    keep = judged_lines(t_s, truth, start_s, after_jump_s)
    err = (np.asarray(est, float) - truth.at(t_s))[keep]
    err = np.where(np.isfinite(err), err, 1.0)  # no estimate where one is defined counts as a full miss
    return float(np.sqrt(np.mean(err**2))) if err.size else math.nan


def sigma_coverage(t_s: np.ndarray, est: np.ndarray, sigma: np.ndarray, truth: Truth, start_s: float,
                   k: float = 2.0) -> float:
    """Share of the judged lines whose estimate lies within k sigma of the truth (0.95 for an honest
    Gaussian sigma at k = 2); a line without an estimate or a sigma counts as outside."""
    keep = judged_lines(t_s, truth, start_s)
    err = np.abs(np.asarray(est, float) - truth.at(t_s))[keep]
    sig = np.asarray(sigma, float)[keep]
    inside = np.isfinite(err) & np.isfinite(sig) & (err <= k * sig)
    return float(inside.mean()) if err.size else math.nan


def level_series(alarms: list[Alarm]) -> tuple[np.ndarray, np.ndarray]:
    """The alarm level as a step function: change times and the level from each."""
    return np.array([-math.inf] + [a.t_s for a in alarms]), np.array([0] + [int(a.level) for a in alarms])


def _crossings(truth: Truth, thr: float, hyst: float) -> tuple[list[float], list[float]]:
    """Rise times (passing thr from below thr - hyst) and fall times (below thr - hyst after passing thr),
    on the samples where the wheels turn: a truth already high when the drive starts, or changed during a
    stand, passes at the first turning sample (no slip is defined while the wheels stand)."""
    rises, falls, above = [], [], False
    turning = truth.driving.astype(bool)
    for t, s in zip(truth.t_s[turning], truth.slip[turning], strict=True):
        if not above and s >= thr:
            above = True
            rises.append(float(t))
        elif above and s < thr - hyst:
            above = False
            falls.append(float(t))
    return rises, falls


def _level_at(times: np.ndarray, levels: np.ndarray, t: float) -> int:
    return int(levels[np.searchsorted(times, t, side="right") - 1])


def rise_delays(alarms: list[Alarm], truth: Truth, level: Level, cfg: AlarmConfig) -> list[float]:
    """Delay of the alarm reaching ``level`` after each rise of the truth through its threshold."""
    return [ta - tr for tr, ta in rise_times(alarms, truth, level, cfg)]


def rise_travel_delays(alarms: list[Alarm], truth: Truth, level: Level, cfg: AlarmConfig) -> list[float]:
    """The rises' delays in commanded travel (m): from the truth passing the threshold to the alarm."""
    return [truth.travel_at(ta) - truth.travel_at(tr) for tr, ta in rise_times(alarms, truth, level, cfg)]


def rise_times(alarms: list[Alarm], truth: Truth, level: Level,
               cfg: AlarmConfig) -> list[tuple[float, float]]:
    """(truth's rise, the alarm it is judged by) per rise of the truth through the level's threshold: the
    alarm's rise (earlier when early), the truth's own time when the alarm was still up from an earlier
    rise (delay 0), inf when it never came."""
    times, levels = level_series(alarms)
    rises, falls = _crossings(truth, cfg.threshold(level), cfg.hysteresis)
    ups = [t for i, t in enumerate(times) if levels[i] >= level and (i == 0 or levels[i - 1] < level)]
    out = []
    for tr in rises:
        if _level_at(times, levels, tr - EARLY_S) >= level:
            since = max([f for f in falls if f < tr], default=-math.inf)
            raised = max(t for t in ups if t <= tr - EARLY_S)
            # raised early in this episode: its (negative) delay; still up from an earlier one: 0
            out.append((tr, raised if raised > since else tr))
            continue
        up = [t for t in ups if t > tr - EARLY_S]
        out.append((tr, up[0] if up else math.inf))
    return out


def clear_delays(alarms: list[Alarm], truth: Truth, level: Level, cfg: AlarmConfig) -> list[float]:
    """Delay of the alarm dropping below ``level`` after each fall of the truth below its clear level."""
    times, levels = level_series(alarms)
    out = []
    for tf in _crossings(truth, cfg.threshold(level), cfg.hysteresis)[1]:
        if _level_at(times, levels, tf) < level:
            out.append(0.0)
            continue
        down = [t for t, lv in zip(times, levels, strict=True) if t > tf and lv < level]
        out.append(down[0] - tf if down else math.inf)
    return out


def false_alarms(alarms: list[Alarm], truth: Truth, cfg: AlarmConfig,
                 window_s: float = FALSE_WINDOW_S) -> int:
    """Alarm rises whose truth stayed below threshold - hysteresis over the window before them."""
    return sum(false_alarms_by_level(alarms, truth, cfg, window_s).values())


def false_alarms_by_level(alarms: list[Alarm], truth: Truth, cfg: AlarmConfig,
                          window_s: float = FALSE_WINDOW_S) -> dict[Level, int]:
    """The false alarms (``false_alarms``) by the level they rose to."""
    count, prev = dict.fromkeys(LEVELS, 0), Level.NONE
    for a in alarms:
        if a.level > prev and is_false(a, truth, cfg, window_s):
            count[a.level] += 1
        prev = a.level
    return count


def is_false(a: Alarm, truth: Truth, cfg: AlarmConfig, window_s: float = FALSE_WINDOW_S,
             level: Level | None = None) -> bool:
    """Whether the truth stayed below threshold - hysteresis of ``level`` (the alarm's own by default) over
    the window before the alarm."""
    sel = (truth.t_s >= a.t_s - window_s) & (truth.t_s <= a.t_s)
    top = float(np.max(truth.slip[sel])) if sel.any() else float(truth.at(np.array([a.t_s]))[0])
    return top < cfg.threshold(a.level if level is None else level) - cfg.hysteresis


def _worst(values: list[float]) -> float:
    """The largest delay; 0 when the history has no such event (the criterion holds vacuously)."""
    return float(max(values)) if values else 0.0


def event_metrics(t_s: np.ndarray, est: np.ndarray, alarms: list[Alarm], truth: Truth, cfg: AlarmConfig,
                  start_s: float, sigma: np.ndarray | None = None) -> dict:
    """The operator's criteria of one run (delays: the worst event, 0 without one; ``*_rises`` count them),
    and with the estimate's sigma how often its 2-sigma band holds the truth."""
    out = {"slip_rmse": slip_rmse(t_s, est, truth, start_s), "false_alarms": false_alarms(alarms, truth, cfg),
           "slip_jumps": len(jump_times(truth)), "truth_blocked_s": truth.blocked_s,
           "slip_sigma_coverage": (math.nan if sigma is None
                                   else sigma_coverage(t_s, est, sigma, truth, start_s))}
    clears: list[float] = []
    for level in LEVELS:
        name = level.name.lower()
        rises = rise_delays(alarms, truth, level, cfg)
        out[f"{name}_delay_s"] = _worst(rises)
        out[f"{name}_rises"] = len(rises)
        falls = clear_delays(alarms, truth, level, cfg)
        out[f"{name}_clear_delay_s"] = _worst(falls)
        clears += falls
    out["alarm_clear_delay_s"] = _worst(clears)
    out["alarm_clears"] = len(clears)
    out.update(false_level_metrics(alarms, truth, cfg))
    if truth.commanded_m is not None:
        for level in TRAVEL_LEVELS:
            out[f"{level.name.lower()}_delay_m"] = _worst(rise_travel_delays(alarms, truth, level, cfg))
    return out


FALSE_NAMES = {Level.CAUTION: "false_cautions", Level.WARNING: "false_warnings", Level.STUCK: "false_stuck"}
"""The metric of each level's false alarms."""
TRAVEL_LEVELS = (Level.WARNING, Level.STUCK)
"""The levels whose rise delays are also judged in commanded travel (``*_delay_m``)."""
EVENT_METRICS = ("slip_rmse", "false_alarms", "slip_jumps", "truth_blocked_s", "slip_sigma_coverage",
                 *(f"{lv.name.lower()}_{k}" for lv in LEVELS for k in ("delay_s", "rises", "clear_delay_s")),
                 "alarm_clear_delay_s", "alarm_clears", *FALSE_NAMES.values())
"""What ``event_metrics`` gives of every truth; a truth with its commanded travel also gives the
``*_delay_m`` of TRAVEL_LEVELS."""


def false_level_metrics(alarms: list[Alarm], truth: Truth, cfg: AlarmConfig) -> dict[str, int]:
    """``false_cautions``, ``false_warnings``, ``false_stuck``: the false alarms by the level they rose to."""
    return {FALSE_NAMES[k]: v for k, v in false_alarms_by_level(alarms, truth, cfg).items()}
