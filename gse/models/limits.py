"""Limit sets (plain Python): a limits file's ranges on telemetry channels, each raising alarms of its own.

A limits file (TOML, ``rover-gse --limits FILE``; the default set is ``gse/limits_default.toml``) has:

- ``[slip]``: the ground's stuck-risk levels (caution, warning, stuck), drawn as the slip plot's limit
  lines and used by the risk box; by default the interface document's LEVEL_THRESHOLDS (the onboard's
  ``[alarm]`` defaults). The slip alarms themselves are the rover's own (alarm_event).
- ``[tip_over]``: the rover's static tip-over angles and the fractions of them that raise caution, warning
  and critical: two limits, ``roll_deg`` and ``pitch_deg`` (nose up and nose down apart).
- ``[[limit]]``: a range per level on any numeric field of a rover packet (``attitude.pitch_rad``,
  ``status.lrf_age_s``...) or on a channel the ground derives (GROUND_CHANNELS).

Each limit is judged on every sample of its channel, at the sample's onboard time: outside a level's range
for ``persist_s`` raises that level's alarm (and the levels under it), back inside by ``deadband`` clears it.
The alarm's source is the limit's name; it has the slip alarms' lifecycle (acknowledge, shelve, clear,
persistence, history), on the ground only: no ack of it goes up.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from estimator.protocols.telemetry import LEVEL_THRESHOLDS, PACKETS, Packet
from estimator.validation import (
    REQUIRED,
    BadValueError,
    Problem,
    Validated,
    check_number,
    check_numbers,
    check_table,
    check_tables,
    choice,
    custom,
    format_problems,
    loads_toml,
    number,
    show,
    text,
)
from gse.models.alarms import LIMIT_LEVEL_NAMES, SLIP, AlarmModel

DEFAULT_FILE = Path(__file__).resolve().parent.parent / "limits_default.toml"
"""The default limit set shipped in the package."""
LOST_PER_S, PACKET_AGE_S = "lines.lost_per_s", "link.packet_age_s"
MATCHED_SHARE = "travel.matched_share"
GROUND_CHANNELS = {
    LOST_PER_S: "scan lines lost per second of onboard time (scan_lines.lost's increase over the last 1 s)",
    PACKET_AGE_S: "seconds of the operator's clock since the last rover packet (its onboard time: the last "
                  "packet's plus the age)",
    MATCHED_SHARE: "share of the moving lines of the last 5 s of onboard time whose travel was estimated "
                   "(estimator_state.travel_valid; lines while the wheels are commanded to turn): the slip "
                   "is observed only through them",
}
"""Channels the ground derives from the telemetry, beside every PACKET.FIELD of the interface document."""
MATCHED_WINDOW_S = 5.0
"""The matched share's window of onboard time; it is judged once its lines span 90 % of it."""
LOST_WINDOW_S = 1.0
LEVEL_KEYS = tuple(LIMIT_LEVEL_NAMES.values())
"""A limit's levels in the file: caution (1), warning (2), critical (3)."""
MAX_FILE_BYTES = 1 << 20


def _rover_fields() -> dict[str, str]:
    """Every numeric field of a rover telemetry kind as 'packet.field', with its unit."""
    return {f"{d.name}.{f.name}": f.unit for d in PACKETS.values() if d.kind == "tm" and not d.bench_only
            for f in d.fields if f.count == 1 and not f.type.startswith("str")}


ROVER_FIELDS = _rover_fields()


def _channel(value: Any) -> str:
    if not isinstance(value, str) or (value not in ROVER_FIELDS and value not in GROUND_CHANNELS):
        raise BadValueError(f"{show(value)} is no channel; allowed: a numeric field of a rover packet as "
                            f"PACKET.FIELD (e.g. attitude.pitch_rad, status.lrf_age_s) or "
                            f"{', '.join(GROUND_CHANNELS)}")
    return value


def _range(value: Any) -> tuple[float, float] | None:
    """[low, high]: in range when low <= value <= high; either may be -inf/inf (TOML's inf: no bound)."""
    if value is None:
        return None
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise BadValueError(f"{show(value)}: expected [low, high], two numbers (-inf or inf: no bound)")
    lo, hi = (float(v) if isinstance(v, float) and math.isinf(v) else check_number(v) for v in value)
    if not lo < hi:
        raise BadValueError(f"{show(value)}: expected low < high")
    return (lo, hi)


_RANGE_SCHEMA = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}


def _level_range(doc: str) -> Any:
    return custom(None, _range, schema=_RANGE_SCHEMA, doc=doc)


@dataclass(frozen=True)
class Limit(Validated):
    """One limit on a channel: the range each level allows (outside it: the level's alarm)."""

    name: str = text(REQUIRED, nonempty=True, doc="the alarm's source, unique in the set")
    channel: str = custom(REQUIRED, _channel, doc="PACKET.FIELD of a rover packet, or a ground channel")
    unit: str = choice("", ("", "deg"), doc="'deg': a channel in rad, shown and judged in degrees")
    caution: tuple[float, float] | None = _level_range("[low, high] allowed before caution")
    warning: tuple[float, float] | None = _level_range("[low, high] allowed before warning")
    critical: tuple[float, float] | None = _level_range("[low, high] allowed before critical")
    persist_s: float = number(0.0, 0.0, 3600.0, doc="onboard seconds a level's condition holds to raise it")
    deadband: float = number(0.0, 0.0, None, doc="how far back inside its range a value clears a level")

    @staticmethod
    def relations(v: Mapping[str, Any]) -> Iterator[Problem]:
        """At least one level; each level's range inside the next one's; 'deg' on a channel in rad only."""
        ranges = [(k, v[k]) for k in LEVEL_KEYS if v.get(k) is not None]
        if not ranges:
            yield "caution", f"a limit needs at least one of {', '.join(LEVEL_KEYS)}"
        for (k1, r1), (k2, r2) in itertools.pairwise(ranges):
            if not (r2[0] <= r1[0] and r1[1] <= r2[1]):
                yield k2, f"{list(r2)} must contain {k1}'s {list(r1)} (a higher level allows more)"
        if v.get("unit") == "deg" and ROVER_FIELDS.get(v.get("channel", "")) != "rad":
            yield "unit", f"'deg' converts a channel in rad; {v.get('channel')!r} is not in rad"

    def ranges(self) -> dict[int, tuple[float, float]]:
        """The range of each level given, by level number."""
        return {lvl: r for lvl, key in LIMIT_LEVEL_NAMES.items() if (r := getattr(self, key)) is not None}


@dataclass(frozen=True)
class SlipLevels(Validated):
    """The ground's stuck-risk levels (slip ratio), by default the interface document's."""

    caution: float = number(LEVEL_THRESHOLDS[1], 0.0, 1.0)
    warning: float = number(LEVEL_THRESHOLDS[2], 0.0, 1.0)
    stuck: float = number(LEVEL_THRESHOLDS[3], 0.0, 1.0)

    @staticmethod
    def relations(v: Mapping[str, Any]) -> Iterator[Problem]:
        """caution < warning < stuck."""
        if not v["caution"] < v["warning"] < v["stuck"]:
            yield "stuck", f"caution < warning < stuck, got {v['caution']}, {v['warning']}, {v['stuck']}"

    def levels(self) -> dict[int, float]:
        """{1: caution, 2: warning, 3: stuck}."""
        return {1: self.caution, 2: self.warning, 3: self.stuck}


def _fractions(value: Any) -> tuple[float, float, float]:
    low, mid, high = check_numbers(value, 3, 0.0, 1.0, lo_open=True)
    if not low < mid < high:
        raise BadValueError(f"{show(value)}: expected three increasing fractions")
    return (low, mid, high)


@dataclass(frozen=True)
class TipOver(Validated):
    """The rover's static tip-over angles (degrees) and the fractions of them that raise each level."""

    roll_deg: float = number(REQUIRED, 0.0, 90.0, lo_open=True, doc="either side down")
    pitch_up_deg: float = number(REQUIRED, 0.0, 90.0, lo_open=True, doc="nose up: over the rear axle")
    pitch_down_deg: float = number(REQUIRED, 0.0, 90.0, lo_open=True, doc="nose down: over the front axle")
    fractions: tuple[float, float, float] = custom((0.4, 0.6, 0.8), _fractions,
                                                   doc="of the angles: caution, warning, critical")
    persist_s: float = number(0.5, 0.0, 3600.0)
    deadband_deg: float = number(1.0, 0.0, 90.0)

    def limits(self) -> tuple[Limit, Limit]:
        """The roll_deg and pitch_deg limits."""
        def one(name: str, channel: str, low: float, high: float) -> Limit:
            levels = {k: (-f * low, f * high) for k, f in zip(LEVEL_KEYS, self.fractions, strict=True)}
            return Limit(name, channel, "deg", **levels, persist_s=self.persist_s, deadband=self.deadband_deg)
        return (one("roll_deg", "attitude.roll_rad", self.roll_deg, self.roll_deg),
                one("pitch_deg", "attitude.pitch_rad", self.pitch_down_deg, self.pitch_up_deg))


@dataclass(frozen=True)
class LimitSet:
    """A limits file: the slip levels, the tip-over angles and every limit (tip-over ones first)."""

    slip: SlipLevels = field(default_factory=SlipLevels)
    tip_over: TipOver | None = None
    limits: tuple[Limit, ...] = ()
    source: str = ""
    """The file it came from ('' for none: the slip levels only)."""


def load_limits(path: str | Path | None = None) -> LimitSet:
    """The limit set of a file (None: the default set shipped in the package); ConfigError naming the file,
    the key, the value and what is allowed."""
    path = Path(DEFAULT_FILE if path is None else path)
    try:
        raw = path.read_bytes()[:MAX_FILE_BYTES + 1]
        if len(raw) > MAX_FILE_BYTES:
            raise ConfigError(f"limits file {path}: larger than {MAX_FILE_BYTES} bytes")
        data = loads_toml(raw.decode("utf-8"))
    except OSError as exc:
        raise ConfigError(f"limits file {path}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"limits file {path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"limits file {path}: not valid TOML ({exc})") from None
    return limit_set(data, str(path))


def limit_set(data: Mapping[str, Any], source: str) -> LimitSet:
    """The limit set of a parsed limits file (``source`` names it in every error)."""
    problems: list[Problem] = [(k, "unknown key; valid keys: slip, tip_over, limit")
                               for k in data if k not in ("slip", "tip_over", "limit")]
    slip_values, found = check_table(SlipLevels, data.get("slip", {}), "slip")
    problems += found
    tip = None
    if "tip_over" in data:
        values, found = check_table(TipOver, data["tip_over"], "tip_over")
        problems += found
        tip = TipOver(**values) if not found else None
    limits, found = check_tables(Limit, data.get("limit", []), "limit")
    problems += found
    every = [*(tip.limits() if tip is not None else ()), *limits]
    names = [lim.name for lim in every]
    for i, lim in enumerate(limits):
        if lim.name == SLIP or names.count(lim.name) > 1:
            problems.append((f"limit[{i}].name", f"{lim.name!r} is taken (by the rover's slip alarms or "
                             "another limit; roll_deg, pitch_deg by [tip_over]): allowed a name of its own"))
    if problems:
        raise ConfigError(format_problems(f"limits file {source}", problems))
    return LimitSet(SlipLevels(**slip_values), tip, tuple(every), source)


@dataclass
class _Judged:
    """One limit's state: the onboard time its value went outside each level's range, its level now."""

    outside_since: dict[int, float] = field(default_factory=dict)
    level: int = 0


class LimitMonitor:
    """Judges each limit of a set on its channel's samples and drives its alarms in the alarm model."""

    def __init__(self, limits: LimitSet, alarms: AlarmModel) -> None:
        self.set, self.alarms = limits, alarms
        self.by_kind: dict[str, list[Limit]] = {}
        for lim in limits.limits:
            kind = lim.channel.split(".")[0] if lim.channel in ROVER_FIELDS else lim.channel
            self.by_kind.setdefault(kind, []).append(lim)
        self.state = {lim.name: _Judged() for lim in limits.limits}
        self._ranges = {lim.name: lim.ranges() for lim in limits.limits}
        """Each limit's ranges by level (a limit is frozen: read once, not at every sample)."""
        self.value: dict[str, float] = {}
        """Each limit's latest value (in its unit)."""
        self._lost: deque[tuple[float, float]] = deque()
        self._matched: deque[tuple[float, bool]] = deque()

    def reset(self) -> None:
        """A new session (the rover restarted): every limit starts again at none."""
        self.state = {name: _Judged() for name in self.state}
        self._lost.clear()
        self._matched.clear()

    def on_packet(self, p: Packet, now_s: float) -> None:
        """A rover packet: judge the limits on its fields (and the ground channels it feeds)."""
        for lim in self.by_kind.get(p.name, ()):
            value = float(p[lim.channel.split(".", 1)[1]])
            self.judge(lim, p.t_s, math.degrees(value) if lim.unit == "deg" else value, now_s)
        if p.name == "scan_lines" and LOST_PER_S in self.by_kind:
            rate = self._lost_rate(p.t_s, float(p["lost"]))
            if rate is not None:
                for lim in self.by_kind[LOST_PER_S]:
                    self.judge(lim, p.t_s, rate, now_s)
        if p.name == "estimator_state" and MATCHED_SHARE in self.by_kind:
            share = self._matched_share(p)
            if share is not None:
                for lim in self.by_kind[MATCHED_SHARE]:
                    self.judge(lim, p.t_s, share, now_s)
        self.tick(now_s)

    def tick(self, now_s: float) -> None:
        """The operator's clock moved: judge the packet-age limits."""
        last_rx, last_t = self.alarms.last_rx_s, self.alarms.last_t_s
        if last_rx is None or not math.isfinite(last_t):
            return
        age = max(0.0, now_s - last_rx)
        for lim in self.by_kind.get(PACKET_AGE_S, ()):
            self.judge(lim, last_t + age, age, now_s)

    def _matched_share(self, p: Packet) -> float | None:
        """The share of the moving lines of the last MATCHED_WINDOW_S with a travel estimate (None until the
        window's lines span 90 % of it: after the start, a long stand or a gap; and while wheels stand)."""
        q, t_s = self._matched, p.t_s
        if q and t_s < q[-1][0]:                              # a new run: its lines start again
            q.clear()
        if not float(p["speed_cmd_mps"]) > 0.0:
            return None
        q.append((t_s, bool(p["travel_valid"])))
        while q and q[0][0] < t_s - MATCHED_WINDOW_S:
            q.popleft()
        if t_s - q[0][0] < 0.9 * MATCHED_WINDOW_S:
            return None
        return sum(valid for _, valid in q) / len(q)

    def _lost_rate(self, t_s: float, lost: float) -> float | None:
        """Lines lost per second over the last LOST_WINDOW_S of onboard time (None until 0.5 s is seen)."""
        q = self._lost
        if q and (t_s < q[-1][0] or lost < q[-1][1]):      # a new run: the counter starts again
            q.clear()
        q.append((t_s, lost))
        while len(q) > 2 and q[1][0] <= t_s - LOST_WINDOW_S:
            q.popleft()
        span = t_s - q[0][0]
        return (lost - q[0][1]) / span if span >= 0.5 * LOST_WINDOW_S else None

    def judge(self, lim: Limit, t_s: float, value: float, now_s: float) -> None:
        """One sample of a limit's channel at onboard time ``t_s``: raise, hold or clear its levels."""
        if not math.isfinite(value) or not math.isfinite(t_s):
            return
        st = self.state[lim.name]
        self.value[lim.name] = value
        ranges = self._ranges[lim.name]
        if not st.level and not st.outside_since and all(lo <= value <= hi for lo, hi in ranges.values()):
            return                       # inside every range at none: nothing to start, raise or clear
        for lvl, (lo, hi) in ranges.items():
            band = lim.deadband if st.level >= lvl else 0.0        # leaving a level needs the deadband
            if lo + band <= value <= hi - band:
                st.outside_since.pop(lvl, None)
            else:
                st.outside_since.setdefault(lvl, t_s)
        level = max((lvl for lvl, t0 in st.outside_since.items()
                     if lvl <= st.level or t_s - t0 >= lim.persist_s), default=0)
        if level > st.level:
            bounds = {lvl: hi if value > hi else lo for lvl, (lo, hi) in ranges.items()}
            self.alarms.limit_thresholds[lim.name] = bounds     # each level raised names its own bound
            self.alarms.on_event(t_s, level, value, bounds[level], math.nan, now_s, source=lim.name)
        elif level or st.level:              # none before and now: nothing to clear, no persistence to run
            self.alarms.on_level(t_s, level, value, now_s, source=lim.name)
        st.level = level
