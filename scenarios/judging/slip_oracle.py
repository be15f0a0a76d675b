"""The best detector for a run's own lines: a CUSUM on the known pre- and post-change slip (the oracle).

Each moving line with a valid travel estimate gives its measured travel ``x`` since the previous valid line
and the commanded travel ``c`` over the same span (the onboard's travel records: ``d_m`` and ``d_cmd_m``).
At a slip s the line's expected travel is (1 - s) c. Told that the slip changes from s0 to s1 and that the
travel's errors are Gaussian with std ``sigma`` (the run's own, measured against the truth), Page's CUSUM
adds each line's log-likelihood ratio

    l = (s1 - s0) c ((1 - (s0 + s1) / 2) c - x) / sigma^2,        g = max(0, g + l),

and raises its alarm at the first line with g > h. A line whose wheels stand (c = 0) adds nothing.

Per rise of the truth through a level's threshold thr (the judge's rises, scenarios.judging.slip_events):

- **the known change**: the truth's shape is its piecewise-linear knots (Ramer-Douglas-Peucker, 0.01).
  On a step (a piece faster than ``JUMP_RATE_PER_S``) s0 and s1 are the step's two values. On a ramp the
  change that matters is the truth passing thr, so s0, s1 = thr -+ delta, delta the smaller distance of
  the ramp's ends from thr: the CUSUM's mid-point is the threshold itself (with a mid-point below it, it
  would alarm before the truth passes on a slow ramp);
- **the no-change part**: the lines before the rise, from the truth's previous fall below
  thr - hysteresis (the judge's falls) or the drive's first moving line: the truth stays below thr there;
  the CUSUM starts at 0 at its first line;
- **the same false-alarm rate**: on those lines the onboard's detector raised k false alarms of the level
  (rises through it that the judge counts false); h is the smallest threshold at which the CUSUM, restarted
  at 0 after each alarm, raises at most k alarms on the same lines (k = 0: h is the statistic's highest
  value there, so the oracle never alarms before the truth passes thr). No no-change line: h = 0;
- **the delay**: the CUSUM runs on from the no-change part (not restarted); the delay is the commanded
  travel from the truth passing thr to the first line from then on with g > h (inf: never; never
  negative: an early alarm of the onboard meets any multiple of it, and its own criterion bounds it).

With h set by the false-alarm rate, the alarm times depend on the mid-point (s0 + s1) / 2 alone (sigma and
s1 - s0 scale l and h alike): the oracle alarms when, over some stretch since the no-change part began,
the rover's measured travel has fallen behind the mid-point slip's by more than its largest shortfall on
the no-change lines. It is an optimistic ceiling (its threshold is chosen on the run's own lines, it knows
where the change comes from and goes to), not a detector the rover could run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimator.slip.alarms import Alarm, AlarmConfig, Level
from scenarios.judging.slip_events import JUMP_RATE_PER_S, Truth, _crossings, is_false, rise_times

KNOT_TOL = 0.01
"""A truth sample is a knot of its shape when the straight line between its neighbouring knots misses it
by more than this."""
BISECT_STEPS = 60
"""Bisection steps of the threshold when the onboard's false alarms are to be matched (k > 0)."""


@dataclass(frozen=True)
class Lines:
    """A run's per-line travel: times, measured travel since the previous valid line and the commanded
    travel over the same span (both 0 on a line without a valid estimate)."""

    t_s: np.ndarray
    x_m: np.ndarray
    c_m: np.ndarray

    @classmethod
    def of(cls, t_s, d_m, d_cmd_m, valid) -> Lines:
        """From the travel records' columns (``d_m``, ``d_cmd_m``, ``travel_valid``)."""
        ok = np.asarray(valid, bool) & np.isfinite(np.asarray(d_m, float))
        return cls(np.asarray(t_s, float), np.where(ok, np.asarray(d_m, float), 0.0),
                   np.where(ok, np.asarray(d_cmd_m, float), 0.0))


@dataclass(frozen=True)
class Change:
    """One rise of the truth through a threshold: when, the CUSUM's pre- and post-change slip, and the
    no-change part (its lines are those with ``start_s <= t < end_s``; ``end_s`` is the rise)."""

    t_rise_s: float
    s0: float
    s1: float
    start_s: float
    end_s: float


def llr(lines: Lines, s0: float, s1: float, sigma_m: float) -> np.ndarray:
    """Each line's log-likelihood ratio of slip s1 against s0."""
    mid = 1.0 - 0.5 * (s0 + s1)
    return (s1 - s0) * lines.c_m * (mid * lines.c_m - lines.x_m) / sigma_m**2


def cusum(ell: np.ndarray) -> np.ndarray:
    """Page's statistic g_i = max(0, g_{i-1} + l_i), from g = 0 before the first line."""
    g, out = 0.0, np.empty(len(ell))
    for i, v in enumerate(ell):
        g = max(0.0, g + float(v))
        out[i] = g
    return out


def alarm_count(ell: np.ndarray, h: float) -> int:
    """Alarms of the CUSUM (g > h) restarted at 0 after each."""
    g, n = 0.0, 0
    for v in ell:
        g = max(0.0, g + float(v))
        if g > h:
            n, g = n + 1, 0.0
    return n


def threshold(ell: np.ndarray, allowed: int) -> float:
    """The smallest h at which the CUSUM raises at most ``allowed`` alarms on these lines."""
    top = float(cusum(ell).max()) if len(ell) else 0.0
    if allowed <= 0 or top <= 0.0:
        return top
    lo, hi = 0.0, top
    if alarm_count(ell, lo) <= allowed:
        return lo
    for _ in range(BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if alarm_count(ell, mid) <= allowed else (mid, hi)
    return hi


def knots(t_s: np.ndarray, slip: np.ndarray, tol: float = KNOT_TOL) -> np.ndarray:
    """Indices of the piecewise-linear knots of a sampled history (Ramer-Douglas-Peucker, in slip units)."""
    keep, stack = {0, len(t_s) - 1}, [(0, len(t_s) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        line = slip[a] + (slip[b] - slip[a]) * (t_s[a + 1:b] - t_s[a]) / (t_s[b] - t_s[a])
        dev = np.abs(slip[a + 1:b] - line)
        k = int(np.argmax(dev))
        if dev[k] > tol:
            keep.add(a + 1 + k)
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return np.array(sorted(keep))


def known_change(truth: Truth, t_rise_s: float, thr: float) -> tuple[float, float]:
    """The CUSUM's (s0, s1) for the truth passing thr at t_rise_s: a step's two values, or thr -+ delta on a
    ramp (see the module docstring)."""
    k = knots(truth.t_s, truth.slip)
    j = int(np.clip(np.searchsorted(truth.t_s[k], t_rise_s, side="left"), 1, len(k) - 1))

    def fast(i: int) -> bool:  # the piece from knot i - 1 to knot i rises as a step does
        a, b = k[i - 1], k[i]
        return bool(truth.slip[b] - truth.slip[a] > JUMP_RATE_PER_S * (truth.t_s[b] - truth.t_s[a]))

    if fast(j):  # a step sampled over a few truth samples is several fast pieces: one step
        lo, hi = j, j
        while lo > 1 and fast(lo - 1):
            lo -= 1
        while hi < len(k) - 1 and fast(hi + 1):
            hi += 1
        return float(truth.slip[k[lo - 1]]), float(truth.slip[k[hi]])
    sa, sb = float(truth.slip[k[j - 1]]), float(truth.slip[k[j]])
    delta = max(min(thr - sa, sb - thr), KNOT_TOL)
    return thr - delta, thr + delta


def changes(truth: Truth, level: Level, cfg: AlarmConfig, first_line_s: float) -> list[Change]:
    """The truth's rises through the level's threshold, each with its known change and no-change part."""
    thr = cfg.threshold(level)
    out = []
    rises, falls = _crossings(truth, thr, cfg.hysteresis)
    for tr in rises:
        s0, s1 = known_change(truth, tr, thr)
        start = max([first_line_s, *(f for f in falls if f < tr)])
        out.append(Change(tr, s0, s1, start, tr))
    return out


def onboard_false(alarms: list[Alarm], truth: Truth, level: Level, cfg: AlarmConfig,
                  start_s: float, end_s: float) -> int:
    """The onboard's false alarms through ``level`` from ``start_s`` to before ``end_s`` (rises to it or
    above from below)."""
    n, prev = 0, Level.NONE
    for a in alarms:
        if prev < level <= a.level and start_s <= a.t_s < end_s and is_false(a, truth, cfg, level=level):
            n += 1
        prev = a.level
    return n


def line_noise_m(lines: Lines, truth: Truth) -> float:
    """Std of the lines' travel about what the true slip gives, (1 - s) c, over the lines with travel."""
    used = lines.c_m > 0
    if not used.any():
        return math.nan
    r = lines.x_m[used] - (1.0 - truth.at(lines.t_s[used])) * lines.c_m[used]
    return float(np.std(r)) if r.size > 1 else math.nan


def oracle_delays(lines: Lines, truth: Truth, alarms: list[Alarm], level: Level, cfg: AlarmConfig,
                  sigma_m: float) -> list[float]:
    """The oracle's delay in commanded travel (m) per rise of the truth through ``level``'s threshold."""
    out = []
    first = float(lines.t_s[0]) if len(lines.t_s) else math.inf
    sigma = sigma_m if math.isfinite(sigma_m) and sigma_m > 0 else 1e-3
    for ch in changes(truth, level, cfg, first):
        ell = llr(lines, ch.s0, ch.s1, sigma)
        run = lines.t_s >= ch.start_s
        quiet = run & (lines.t_s < ch.end_s)
        k = onboard_false(alarms, truth, level, cfg, ch.start_s, ch.end_s)
        h = threshold(ell[quiet], k)
        g = cusum(ell[run])
        after = (lines.t_s[run] >= ch.end_s) & (g > h)
        t_alarm = float(lines.t_s[run][np.argmax(after)]) if after.any() else math.inf
        out.append(truth.travel_at(t_alarm) - truth.travel_at(ch.t_rise_s))
    return out


def oracle_metrics(lines: Lines, truth: Truth, alarms: list[Alarm], cfg: AlarmConfig) -> dict[str, float]:
    """``oracle_warning_delay_m``, ``oracle_stuck_delay_m`` (the worst rise, 0 without one, as the onboard's)
    and ``oracle_line_noise_mm``, the per-line travel noise the oracle is told."""
    sigma = line_noise_m(lines, truth)
    out: dict[str, float] = {"oracle_line_noise_mm": sigma * 1e3}
    for level in (Level.WARNING, Level.STUCK):
        delays = oracle_delays(lines, truth, alarms, level, cfg, sigma)
        out[f"oracle_{level.name.lower()}_delay_m"] = float(max(delays)) if delays else 0.0
    return out


def restarted(ell: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The CUSUM restarted at 0 after each alarm: its statistic and where it raised (g > h)."""
    g, out, fired = 0.0, np.empty(len(ell)), np.zeros(len(ell), bool)
    for i, v in enumerate(ell):
        g = max(0.0, g + float(v))
        out[i] = g
        if g > h:
            fired[i], g = True, 0.0
    return out, fired


def roc_events(lines: Lines, truth: Truth, alarms: list[Alarm], level: Level, cfg: AlarmConfig,
               shortfalls_m: np.ndarray) -> list[dict]:
    """Per rise of the truth through ``level``: its no-change part's driving time and the onboard's false
    alarms there and delay (m), the oracle's delay at the onboard's rate (m), and at each threshold the
    oracle's false alarms on that part and its delay (m).

    A threshold is a shortfall H (m): the CUSUM alarms once the measured travel has fallen behind the
    mid-point slip's by more than H over some stretch, h = H (s1 - s0) c / sigma^2 with c the median
    commanded travel of a line, so that one H means one detector across events, runs and speeds."""
    sigma = line_noise_m(lines, truth)
    sigma = sigma if math.isfinite(sigma) and sigma > 0 else 1e-3
    first = float(lines.t_s[0]) if len(lines.t_s) else math.inf
    onboard = dict(rise_times(alarms, truth, level, cfg))
    matched = oracle_delays(lines, truth, alarms, level, cfg, sigma)
    dt = np.r_[np.diff(truth.t_s), 0.0]
    c_line = float(np.median(lines.c_m[lines.c_m > 0])) if (lines.c_m > 0).any() else 0.0
    out = []
    for ch, at_rate in zip(changes(truth, level, cfg, first), matched, strict=True):
        ell = llr(lines, ch.s0, ch.s1, sigma)
        run = lines.t_s >= ch.start_s
        t_run, quiet = lines.t_s[run], lines.t_s[run] < ch.end_s
        part = truth.driving.astype(bool) & (truth.t_s >= ch.start_s) & (truth.t_s < ch.end_s)
        fa, delay = [], []
        for shortfall in shortfalls_m:
            _, fired = restarted(ell[run], float(shortfall) * (ch.s1 - ch.s0) * c_line / sigma**2)
            fa.append(int(fired[quiet].sum()))
            later = fired & ~quiet
            t_alarm = float(t_run[np.argmax(later)]) if later.any() else math.inf
            delay.append(truth.travel_at(t_alarm) - truth.travel_at(ch.t_rise_s))
        out.append({"t_rise_s": ch.t_rise_s, "s0": ch.s0, "s1": ch.s1, "quiet_drive_s": float(dt[part].sum()),
                    "onboard_false": onboard_false(alarms, truth, level, cfg, ch.start_s, ch.end_s),
                    "onboard_delay_m": truth.travel_at(onboard.get(ch.t_rise_s, math.inf))
                    - truth.travel_at(ch.t_rise_s),
                    "oracle_delay_m": at_rate, "oracle_false": fa, "oracle_delays_m": delay})
    return out
