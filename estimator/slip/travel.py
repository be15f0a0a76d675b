"""The onboard travel/slip stage (paper section 5): LineResults in, per-line travel, slip and alarms out.

The standing lines become the reference map, in the standing rover's level frame (one mean
attitude for the whole sweep: the rover stands still). Each moving line, in the level frame of the
rover at its time (its odometry position removed), is matched against it with a registry matcher;
the prior is the previous estimated position and the commanded travel since then (wheel
odometry's ``travel_m`` differences: encoders count the shaft rotation, slip included). Equation 3
gives the travel, the SlipFilter the slip ratio, StuckAlarm the alarms; equation 4 and the paper's
spline are available over the stored records.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from estimator.errors import ConfigError
from estimator.geometry.compensation import level_points
from estimator.mapping.pipeline import LineResult
from estimator.slip.alarms import Alarm, AlarmConfig, StuckAlarm
from estimator.slip.filter import SlipEstimate, SlipFilter, SlipFilterConfig
from estimator.slip.map_fusion import FusionGate, MapFusion, MapFusionConfig
from estimator.slip.matching import MATCHERS, MatchConfig, MatchPrior, get_matcher
from estimator.slip.paper_slip import slip_eq4, spline_slip
from estimator.slip.reference.refmap import LevelLine, ReferenceMap, RefMapConfig
from estimator.slip.travel_estimate import TravelEstimate
from estimator.validation import Validated, choice, flag, instance, integer, number


@dataclass(frozen=True)
class TravelConfig(Validated):
    """Matcher by registry name (its config: None for its default), slip and alarm settings."""

    matcher: str = choice("dense", tuple(MATCHERS), doc="matcher by registry name")
    matcher_config: MatchConfig | None = instance(None, MatchConfig, optional=True,
                                                   doc="the matcher's own config (None: its default)")
    average_standing: bool = flag(True, doc="compensate the standing reference scan with its mean attitude")
    eq4_lines: int = integer(20, 0)
    spline_knot_s: float = number(2.0, 0.0, None, lo_open=True)
    """Knot spacing of the paper's quadratic spline smoothing (seconds of device time)."""
    speed_window_s: float = number(1.0, 0.0, None, lo_open=True)
    alarm_max_sigma: float = number(0.15, 0.0, None, lo_open=True)
    """The alarms start once the filter's slip std first falls to this (its start transient is not seen)."""
    refmap: RefMapConfig = instance(RefMapConfig(), RefMapConfig)
    slip_filter: SlipFilterConfig = instance(SlipFilterConfig(), SlipFilterConfig)
    alarm: AlarmConfig = instance(AlarmConfig(), AlarmConfig)
    map_fusion: MapFusionConfig = instance(MapFusionConfig(), MapFusionConfig)
    """Confident moving lines fused into the reference map ahead of the rover (estimator.slip.map_fusion)."""


@dataclass(frozen=True)
class TravelRecord:
    """One moving line: its travel estimate, commanded travel and speed, slip and alarm changes."""

    index: int
    t_s: float
    travel: TravelEstimate
    d_cmd_m: float
    v_cmd_mps: float
    slip: SlipEstimate
    alarms: tuple[Alarm, ...] = ()
    line_d_cmd_m: float = math.nan
    """The commanded travel since the previous line (what the slip filter is fed)."""
    alarm_slip: float = math.nan
    """The slip the alarms judged (their own filter's, SlipWatch), clamped to [0, 1]."""
    alarm_sigma: float = math.nan
    """That filter's own std."""


def level_line(result: LineResult, origin: np.ndarray,
               attitude: tuple[float, float] | None = None) -> LevelLine:
    """A LineResult as a refmap LevelLine about ``origin``; ``attitude`` (roll, pitch) re-levels it."""
    pos = np.asarray(result.pose.position, dtype=float)
    if attitude is None:
        pts = result.local_compensated
        roll, pitch = result.attitude.roll, result.attitude.pitch
    else:
        roll, pitch = attitude
        pts = level_points(result.local_uncompensated, roll, pitch, result.pose.yaw)
    pts = pts + (pos - origin)
    return LevelLine(result.t_s, pts, result.tilt_rad, roll, pitch, result.pose.yaw,
                     attitude_steady=not result.attitude_changed)


def reference_map(standing: list[LineResult], config: TravelConfig) -> tuple[ReferenceMap, np.ndarray]:
    """Reference map of the standing lines and its origin (the standing rover's mean position)."""
    if not standing:
        raise ConfigError("reference_map: no standing line to build the reference map from")
    origin = np.mean([np.asarray(r.pose.position, dtype=float) for r in standing], axis=0)
    att = None
    if config.average_standing:
        att = (float(np.mean([r.attitude.roll for r in standing])),
               float(np.mean([r.attitude.pitch for r in standing])))
    lines = [level_line(r, origin, att) for r in standing]
    return ReferenceMap.from_lines(lines, config.refmap), origin


class SlipWatch:
    """The slip filter and the stuck alarms of the travel stage: one line's travel estimate in, slip out.

    The filter starts at the first line with a commanded speed; the alarms start once their filter's slip
    std first falls to ``alarm_max_sigma`` (its start-up transient is not judged). The alarms judge a
    filter of their own, fed the same lines (``alarm_filter``: the reported filter's settings with the
    alarm config's ``slip_rate_tau_s`` and ``slip_accel_noise``); where those equal the reported filter's,
    one filter serves both.
    """

    def __init__(self, config: TravelConfig) -> None:
        self.config = config
        self.alarm = StuckAlarm(config.alarm)
        self._fed = False
        self._alarms_on = False
        self.filter, self.alarm_filter = self._filters()
        self.alarm_slip: SlipEstimate | None = None
        """The alarms' filter's estimate of the last line (None before the first)."""

    def _filters(self) -> tuple[SlipFilter, SlipFilter]:
        """The reported filter and the alarms' (the same object where their settings are the same)."""
        own = self.config.slip_filter
        judged = replace(own, slip_rate_tau_s=self.config.alarm.slip_rate_tau_s,
                         slip_accel_noise=self.config.alarm.slip_accel_noise)
        reported = SlipFilter(own)
        return reported, reported if judged == own else SlipFilter(judged)

    def restart(self) -> None:
        """New slip filters (after a gap in the data): their windows start again, and the alarms (their level
        kept) are judged again once their filter's slip std has fallen to ``alarm_max_sigma``."""
        self.filter, self.alarm_filter = self._filters()
        self._fed = False
        self._alarms_on = False

    def update(self, est: TravelEstimate, d_cmd_m: float,
               v_cmd_mps: float) -> tuple[SlipEstimate, list[Alarm]]:
        """One line: its travel estimate, the commanded travel since the previous line and speed."""
        if v_cmd_mps >= self.filter.config.v_min_mps or self._fed:
            slip = self.filter.update(est, d_cmd_m)
            judged = slip if self.alarm_filter is self.filter else self.alarm_filter.update(est, d_cmd_m)
            self._fed = True
        else:
            slip = judged = SlipEstimate(est.t_s, math.nan, math.nan, math.nan, math.nan, False,
                                         "commanded speed not known yet")
        self.alarm_slip = judged
        # the alarms are judged with their filter's own sigma: the reported one also carries its lag
        settled = judged.valid and judged.filter_sigma <= self.config.alarm_max_sigma
        self._alarms_on = self._alarms_on or settled
        if judged.valid and self._alarms_on:
            return slip, self.alarm.update(est.t_s, judged.slip, judged.filter_sigma,
                                           (judged.slip_raw, judged.evidence_sigma))
        if not judged.valid:
            self.alarm.undefined()
        return slip, []


class TravelStage:
    """Per-line travel and slip of the moving rover against the standing reference map.

    ``reference``: the map and origin of these standing lines when already built (``reference_map``
    with the same ``average_standing`` and ``refmap`` settings), so that two stages share one map.
    ``slip``: False for a stage that only matches (the attitude refinement's): no slip filter, no alarms.
    """

    def __init__(self, standing: list[LineResult], config: TravelConfig | None = None,
                 reference: tuple[ReferenceMap, np.ndarray] | None = None, slip: bool = True) -> None:
        self.config = config or TravelConfig()
        self.matcher = get_matcher(self.config.matcher, self.config.matcher_config)
        self.refmap, self.origin = reference_map(standing, self.config) if reference is None else reference
        last = max(standing, key=lambda r: r.t_s)
        self._y = 0.0
        self._z = 0.0
        self._x = 0.0
        self._travel_cmd = last.pose.travel_m
        self._t = last.t_s
        self._cmd_since_valid = 0.0
        self._cmd_hist: deque[tuple[float, float]] = deque()
        self.watch = SlipWatch(self.config) if slip else None
        self.records: list[TravelRecord] = []
        self.last_line: LevelLine | None = None
        self.last_prior: MatchPrior | None = None
        """The level line and the prior of the last update (the attitude refinement fits them again)."""
        fusing = self.config.map_fusion.enabled and self.watch is not None
        self.fusion = MapFusion(self.refmap, self.config.map_fusion) if fusing else None
        """Moving lines fused into the reference map (None: the standing map alone)."""
        self._changes = (0, 0)
        self._changed_t = -math.inf

    def update(self, result: LineResult) -> TravelRecord:
        """Match one moving line and update the slip filter and the alarms."""
        d_cmd = result.pose.travel_m - self._travel_cmd
        v_cmd = self._commanded_speed(result.t_s, result.pose.travel_m)
        self._travel_cmd, self._t = result.pose.travel_m, result.t_s
        self._cmd_since_valid += d_cmd
        line = level_line(result, np.asarray(result.pose.position, dtype=float))
        x_odo = float(result.pose.position[0] - self.origin[0])
        prior = MatchPrior(self._y, self._cmd_since_valid, x_odo, self._z)
        est = self.matcher.match(line, self.refmap, prior)
        self.last_line, self.last_prior = line, prior
        if est.valid:
            self._y, self._x = est.y_m, x_odo
            self._z = est.z_m if math.isfinite(est.z_m) else self._z
        nan = math.nan
        judged = (nan, nan)
        if self.watch is not None:
            slip, alarms = self.watch.update(est, d_cmd, v_cmd)
            if self.watch.alarm_slip is not None:
                judged = (self.watch.alarm_slip.slip, self.watch.alarm_slip.filter_sigma)
        else:
            slip, alarms = SlipEstimate(est.t_s, nan, nan, nan, nan, False, "not estimated"), []
        rec = TravelRecord(result.index, result.t_s, est, self._cmd_since_valid if est.valid else 0.0,
                           v_cmd, slip, tuple(alarms), d_cmd, *judged)
        if self.fusion is not None:
            self._fuse(line, est, x_odo, rec)
        if est.valid:
            self._cmd_since_valid = 0.0
        self.records.append(rec)
        return rec

    def _fuse(self, line: LevelLine, est: TravelEstimate, x_odo: float, rec: TravelRecord) -> None:
        """Fuse the line into the reference map when its match is confident and consistent."""
        assert self.fusion is not None and self.watch is not None
        filt = self.watch.filter
        changes = (filt.jumps, filt.relocks)
        if changes != self._changes:
            self._changes, self._changed_t = changes, rec.t_s
        quiet = rec.t_s - self._changed_t >= self.config.map_fusion.quiet_s
        state = filt.state
        y_f = sd_f = math.nan
        if state is not None and est.valid:  # the filter's position in the map's Y (travel: along the slope)
            y_f = est.y_m + (state.mean[0] - filt.measured_position_m) * math.cos(line.pitch_rad)
            sd_f = math.sqrt(max(state.covariance[0][0], 0.0))
        gate = FusionGate(rec.d_cmd_m, filt.innovation_sigmas if rec.slip.valid else math.nan,
                          rec.slip.rejected, quiet, y_f, sd_f)
        self.fusion.consider(line.points, est, x_odo, gate)

    def restart_slip(self) -> None:
        """After lines dropped for a gap in their data: the slip filter and the commanded speed's window
        start again at the next line (the map, the travel prior and the alarms' level are kept)."""
        self._cmd_hist.clear()
        if self.watch is not None:
            self.watch.restart()

    def _commanded_speed(self, t_s: float, travel_m: float) -> float:
        """Commanded speed over the last speed_window_s of odometry (encoder counts are coarse per line)."""
        self._cmd_hist.append((t_s, travel_m))
        while len(self._cmd_hist) > 2 and t_s - self._cmd_hist[1][0] >= self.config.speed_window_s:
            self._cmd_hist.popleft()
        t0, x0 = self._cmd_hist[0]
        return (travel_m - x0) / (t_s - t0) if t_s > t0 else 0.0

    def run(self, moving: list[LineResult]) -> list[TravelRecord]:
        """Update with every moving line in time order; the new records."""
        return [self.update(r) for r in sorted(moving, key=lambda r: r.t_s)]


def eq4_series(records: list[TravelRecord], n: int) -> np.ndarray:
    """Raw equation 4 slip per record over n + 1 lines (invalid lines count neither travel nor command)."""
    d = np.array([r.travel.d_m if r.travel.valid else 0.0 for r in records])
    c = np.array([r.d_cmd_m for r in records])
    return slip_eq4(d, c, n)


def travel_history(records: list[TravelRecord]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, cumulative estimated travel (NaN where invalid) and cumulative commanded travel."""
    t = np.array([r.t_s for r in records])
    d = np.array([r.travel.d_m if r.travel.valid else 0.0 for r in records])
    ok = np.array([r.travel.valid for r in records])
    cmd = np.cumsum([r.d_cmd_m for r in records])
    return t, np.where(ok, np.cumsum(d), np.nan), cmd


def spline_series(records: list[TravelRecord], knot_s: float = 2.0) -> np.ndarray:
    """The paper's smoothing: quadratic spline of the travel history, slip against the commanded speed."""
    t, x, _ = travel_history(records)
    v = np.array([r.v_cmd_mps for r in records])
    return spline_slip(t, x, v, knot_s)
