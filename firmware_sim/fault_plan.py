"""Scheduled faults: the catalogue of fault kinds, one validated fault, and the plan the devices consult.

A fault names its ``target`` (a device: ``lrf``, ``can``, ``amu``, ``tilt``, ``wheels``; or ``world``,
``link``), its ``kind`` (``FAULT_KINDS``), when it starts (``start_s``, simulated seconds after the
plan's origin: the onboard's first command in a run) and, as its kind needs, a ``duration_s``, a
``rate`` (the chance per scan, frame or datagram) and a kind's own parameter (``bias_mm``...).

The devices never keep their own schedule: each asks the one ``FaultPlan`` of a run whether a kind is
active at a device time (``active_at``), which faults have begun since it last asked (``onsets``, for
one-shot kinds such as a reboot) and whether a rate fault hits one item (``hit``, a draw that depends
only on the plan's seed, the fault and the item's device time, never on how threads interleave). The
plan keeps the bench-only log of what happened: each fault's begin and end at its scheduled time and
what it did (``count``: scans dropped, frames delayed...), for the recording and the result.
"""

from __future__ import annotations

import math
import random
import threading
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from estimator.validation import (
    REQUIRED,
    BadValueError,
    Problem,
    Validated,
    check_tables,
    choice,
    custom,
    number,
    number_pair,
    show,
    text,
)


@dataclass(frozen=True)
class KindSpec:
    """What a fault kind needs (fields that must be given), may take, and what it does."""

    doc: str
    needs: tuple[str, ...] = ()
    takes: tuple[str, ...] = ()
    one_shot: bool = False
    """It happens once, at start_s (a reboot, a reset, an impact), unless a duration_s is given."""


_WINDOW = ("duration_s",)
_RATE = ("rate",)

FAULT_KINDS: Mapping[str, Mapping[str, KindSpec]] = {
    "lrf": {
        "silent": KindSpec("the sensor sends nothing (no scan, no reply) for duration_s", _WINDOW),
        "reboot": KindSpec("power cycle: timestamp counter restarts from 0, laser off, default settings, "
                           "every stream ended and every connection dropped", one_shot=True),
        "tcp_reset": KindSpec("the TCP connection of each host is reset (RST); the sensor keeps running",
                              one_shot=True),
        "pty_reopen": KindSpec("the USB device vanishes (its pty closed) for duration_s and returns under "
                               "the same name", _WINDOW),
        "drop": KindSpec("a streamed scan is lost at the given rate", _RATE, _WINDOW),
        "duplicate": KindSpec("a streamed scan is sent twice at the given rate", _RATE, _WINDOW),
        "truncate": KindSpec("a streamed scan is cut short at the given rate", _RATE, _WINDOW),
        "bitflip": KindSpec("one bit of a streamed scan is flipped at the given rate", _RATE, _WINDOW),
        "unstable": KindSpec("a streamed scan is answered 0M (unstable) at the given rate", _RATE, _WINDOW),
        "stuck_mirror": KindSpec("the same scan is repeated (its timestamp advancing) for duration_s",
                                 _WINDOW),
        "range_bias": KindSpec("every range is off by bias_mm for duration_s", ("duration_s", "bias_mm")),
        "no_echo": KindSpec("a burst of no-echo codes (rain, dust): each step has no echo at the given rate "
                            "for duration_s", ("duration_s", "rate")),
    },
    "can": {
        "unplug": KindSpec("the SLCAN adapter is unplugged (its pty vanishes) for duration_s, then returns",
                           _WINDOW),
        "bus_off": KindSpec("the adapter's controller is bus-off for duration_s: no frame either way, its "
                            "status flags say so", _WINDOW),
        "error_passive": KindSpec("the adapter's controller is error-passive for duration_s (frames pass, "
                                  "its status flags say so)", _WINDOW),
        "drop": KindSpec("a frame on the bus is lost at the given rate", _RATE, _WINDOW),
        "duplicate": KindSpec("a frame on the bus is delivered twice at the given rate", _RATE, _WINDOW),
        "delay": KindSpec("a frame is delayed by delay_s at the given rate", ("rate", "delay_s"), _WINDOW),
    },
    "amu": {
        "silent": KindSpec("the AMU sends no frame for duration_s", _WINDOW),
        "reboot": KindSpec("power cycle: output stops until the next start command, its counter restarts",
                           one_shot=True),
        "stuck": KindSpec("the AMU repeats one value for duration_s", _WINDOW),
        "bias": KindSpec("roll and pitch are off by bias_deg for duration_s", ("duration_s", "bias_deg")),
        "spike": KindSpec("one cycle's roll and pitch jump by spike_deg (at the given rate per cycle over "
                          "duration_s when both are given)", ("spike_deg",), ("rate", "duration_s"),
                          one_shot=True),
    },
    "tilt": {
        "silent": KindSpec("the tilt motor driver sends no status for duration_s", _WINDOW),
        "stall": KindSpec("the tilt motor does not move and its status reports a stall for duration_s",
                          _WINDOW),
    },
    "wheels": {
        "silent": KindSpec("the wheel motor drivers send no status for duration_s", _WINDOW, ("wheel",)),
        "stall": KindSpec("a wheel motor driver reports a stall (its wheel does not turn) for duration_s",
                          _WINDOW, ("wheel",)),
    },
    "world": {
        "wheel_stall": KindSpec("a wheel is stalled (it does not turn) for duration_s",
                                ("duration_s", "wheel")),
        "soft_soil": KindSpec("a patch of soft soil between span_m (world y, metres: along the rover's "
                              "start heading) where the wheels slip by slip", ("span_m", "slip")),
        "rock_impact": KindSpec("a rock strikes the rover: an attitude spike of spike_deg", ("spike_deg",),
                                one_shot=True),
    },
    "link": {
        "drop": KindSpec("a telemetry datagram is lost at the given rate", _RATE, _WINDOW),
        "reorder": KindSpec("a telemetry datagram is held back behind the next at the given rate",
                            _RATE, _WINDOW),
        "uplink_delay": KindSpec("every ground command is delayed by delay_s for duration_s",
                                 ("duration_s", "delay_s")),
    },
}
"""Every fault kind by target: what it does, what it needs and what else it takes."""

PARAMETERS = ("duration_s", "rate", "bias_mm", "bias_deg", "spike_deg", "delay_s", "slip", "wheel", "span_m")
"""The fields a kind may need or take (every other field of a fault is common to all kinds)."""


def kind_spec(target: str, kind: str) -> KindSpec:
    """The catalogue's entry of a target's kind (KeyError naming the allowed kinds)."""
    kinds = FAULT_KINDS[target]
    if kind not in kinds:
        raise KeyError(f"{kind!r} is not a fault of {target}; allowed: {', '.join(kinds)}")
    return kinds[kind]


_SPAN_CHECK, _SPAN_SCHEMA = number_pair(-1000.0, 1000.0)


@dataclass(frozen=True)
class FaultEvent(Validated):
    """One scheduled fault: target, kind, start time and the parameters its kind needs."""

    target: str = choice(REQUIRED, tuple(FAULT_KINDS), doc="what breaks: a device, the world or the link")
    kind: str = text(doc="what happens (FAULT_KINDS[target])")
    start_s: float = number(0.0, 0.0, doc="simulated seconds after the plan's origin (first command)")
    duration_s: float | None = number(None, 0.0, lo_open=True, optional=True, doc="how long it lasts")
    rate: float | None = number(None, 0.0, 1.0, lo_open=True, optional=True,
                                doc="chance per scan, frame or datagram")
    bias_mm: float | None = number(None, -10000.0, 10000.0, optional=True, doc="range bias (lrf.range_bias)")
    bias_deg: float | None = number(None, -30.0, 30.0, optional=True, doc="attitude bias (amu.bias)")
    spike_deg: float | None = number(None, -90.0, 90.0, optional=True, doc="attitude spike (amu.spike, "
                                     "world.rock_impact)")
    delay_s: float | None = number(None, 0.0, 60.0, lo_open=True, optional=True, doc="delay (can.delay, "
                                   "link.uplink_delay)")
    slip: float | None = number(None, 0.0, 1.0, optional=True, doc="slip ratio (world.soft_soil)")
    wheel: str | None = custom(None, lambda v: v if v is None else _wheel_name(v),
                               schema={"type": "string"}, doc="a wheel by name (front_left...)")
    span_m: tuple[float, float] | None = custom(None, lambda v: None if v is None else _SPAN_CHECK(v),
                                                schema=_SPAN_SCHEMA, doc="[from, to] on world y (soft_soil)")
    note: str = text("", doc="free text shown with the fault in logs and reports")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The kind exists for the target; its needed fields are given and no field it does not take."""
        target, kind = values["target"], values.get("kind")
        kinds = FAULT_KINDS[target]
        if not isinstance(kind, str) or kind not in kinds:
            return [("kind", f"{show(kind)} is not a fault of {target}; allowed: {', '.join(kinds)}")]
        spec = kinds[kind]
        problems: list[Problem] = [(name, f"missing: {target}.{kind} needs {name}")
                                   for name in spec.needs if values.get(name) is None]
        problems += [(name, f"{show(values[name])}: {target}.{kind} takes no {name} "
                            f"(it takes: {', '.join(spec.needs + spec.takes) or 'nothing more'})")
                     for name in PARAMETERS
                     if values.get(name) is not None and name not in spec.needs + spec.takes]
        return problems

    @property
    def spec(self) -> KindSpec:
        """This fault's entry in the catalogue."""
        return FAULT_KINDS[self.target][self.kind]

    @property
    def instant(self) -> bool:
        """It happens once at start_s (a one-shot kind given no duration)."""
        return self.spec.one_shot and self.duration_s is None

    @property
    def name(self) -> str:
        """``target.kind``."""
        return f"{self.target}.{self.kind}"

    def as_dict(self) -> dict[str, Any]:
        """The fields that are set, as a TOML/JSON table."""
        out: dict[str, Any] = {"target": self.target, "kind": self.kind, "start_s": self.start_s}
        for name in (*PARAMETERS, "note"):
            value = getattr(self, name)
            if value not in (None, ""):
                out[name] = list(value) if isinstance(value, tuple) else value
        return out


def _wheel_name(value: Any) -> str:
    """A wheel name: a non-empty identifier (the bench checks it against the rover's wheels)."""
    if not isinstance(value, str) or not value.isidentifier():
        raise BadValueError(f"{show(value)} is not allowed; allowed: a wheel name such as 'front_left'")
    return value


def parse_faults(items: Any, path: str = "faults") -> tuple[list[FaultEvent], list[Problem]]:
    """The ``[[faults]]`` array of a file: the faults and every problem (``faults[i].key: message``)."""
    return check_tables(FaultEvent, items, path)


@dataclass
class ScheduledFault:
    """A fault placed on the simulated time line: when it begins and ends, what it did so far."""

    event: FaultEvent
    index: int
    begin_s: float
    end_s: float
    effects: Counter[str] = field(default_factory=Counter)
    begun: bool = False
    ended: bool = False

    def covers(self, t_s: float) -> bool:
        """True while the fault acts at device time t_s (an instant fault: never; see onsets)."""
        return self.begin_s <= t_s < self.end_s

    def as_dict(self) -> dict[str, Any]:
        """The fault as scheduled, with what it did (the result's bench-only fault log)."""
        end = None if math.isinf(self.end_s) else round(self.end_s, 6)
        return {**self.event.as_dict(), "index": self.index, "begin_s": round(self.begin_s, 6),
                "end_s": end, "effects": dict(self.effects)}


EdgeListener = Callable[[dict[str, Any]], None]


class FaultPlan:
    """The faults of one run, placed once the plan's origin is known; asked by every device.

    Before ``arm`` nothing is active. ``inject`` adds a fault by hand while the devices run (its start
    counts from the moment it is injected). Thread-safe: devices on several threads may ask at once.
    """

    def __init__(self, events: Iterable[FaultEvent] = (), seed: int = 0) -> None:
        self.seed = int(seed)
        self.pending: list[FaultEvent] = list(events)
        self.faults: list[ScheduledFault] = []
        self.origin_s: float | None = None
        self.log: list[dict[str, Any]] = []
        """Bench-only events in order: each fault's begin and end at its scheduled simulated time."""
        self.listeners: list[EdgeListener] = []
        self._lock = threading.RLock()
        self._given: dict[str, set[int]] = {}

    def __bool__(self) -> bool:
        return bool(self.pending or self.faults)

    def arm(self, origin_s: float) -> None:
        """Place the scheduled faults from origin_s on (once; later calls are ignored)."""
        with self._lock:
            if self.origin_s is not None:
                return
            self.origin_s = origin_s
            for event in self.pending:
                self._place(event, origin_s)
            self.pending.clear()

    def schedule(self, events: Iterable[FaultEvent]) -> None:
        """More scheduled faults (a fault file beside a scenario): placed at ``arm``, or at once from the
        origin if the plan is armed already."""
        with self._lock:
            for event in events:
                if self.origin_s is None:
                    self.pending.append(event)
                else:
                    self._place(event, self.origin_s)

    def inject(self, event: FaultEvent, now_s: float) -> ScheduledFault:
        """Add a fault by hand: it begins ``event.start_s`` after now_s."""
        with self._lock:
            return self._place(event, now_s)

    def _place(self, event: FaultEvent, origin_s: float) -> ScheduledFault:
        begin = origin_s + event.start_s
        if event.instant:
            end = begin
        else:
            end = begin + event.duration_s if event.duration_s is not None else math.inf
        fault = ScheduledFault(event, len(self.faults), begin, end)
        self.faults.append(fault)
        return fault

    def tick(self, now_s: float) -> None:
        """Log the begin and end of every fault whose time has come (at its scheduled time)."""
        edges: list[dict[str, Any]] = []
        with self._lock:
            for fault in self.faults:
                if not fault.begun and now_s >= fault.begin_s:
                    fault.begun = True
                    edges.append(self._edge(fault, "begin", fault.begin_s))
                if fault.begun and not fault.ended and now_s >= fault.end_s and not fault.event.instant:
                    fault.ended = True
                    edges.append(self._edge(fault, "end", fault.end_s))
            self.log.extend(edges)
        for edge in edges:
            for listener in self.listeners:
                listener(edge)

    @staticmethod
    def _edge(fault: ScheduledFault, edge: str, t_s: float) -> dict[str, Any]:
        return {"t_s": round(t_s, 6), "edge": edge, "fault": fault.event.name, "index": fault.index,
                **fault.event.as_dict()}

    def active_at(self, target: str, kind: str, t_s: float) -> ScheduledFault | None:
        """The fault of this target and kind acting at device time t_s (the latest placed), or None."""
        with self._lock:
            for fault in reversed(self.faults):
                ev = fault.event
                if ev.target == target and ev.kind == kind and fault.covers(t_s):
                    return fault
        return None

    def active(self, target: str, kinds: Sequence[str], t_s: float) -> list[ScheduledFault]:
        """Every fault of this target among ``kinds`` acting at device time t_s, in placing order."""
        with self._lock:
            return [f for f in self.faults if f.event.target == target and f.event.kind in kinds
                    and f.covers(t_s)]

    def onsets(self, consumer: str, target: str, kind: str, now_s: float) -> list[ScheduledFault]:
        """Faults of this target and kind begun by now_s that ``consumer`` has not been given yet."""
        with self._lock:
            given = self._given.setdefault(consumer, set())
            due = [f for f in self.faults if (f.event.target, f.event.kind) == (target, kind)
                   and f.begin_s <= now_s and f.index not in given]
            given.update(f.index for f in due)
            return due

    def hit(self, fault: ScheduledFault, item_key: float | int) -> bool:
        """A rate draw for one item (a scan, a frame, a datagram) named by its device time or number.

        The draw is a function of the plan's seed, the fault and the item only: the same seed gives the
        same hits whatever the order in which the devices ask.
        """
        rate = fault.event.rate
        if rate is None:
            return True
        key = round(item_key * 1_000_000) if isinstance(item_key, float) else int(item_key)
        return random.Random(f"{self.seed}:{fault.index}:{key}").random() < rate

    def draw(self, fault: ScheduledFault, item_key: float | int, salt: str = "") -> float:
        """A uniform draw in [0, 1) for one item (the same rules as ``hit``), e.g. which bit to flip."""
        key = round(item_key * 1_000_000) if isinstance(item_key, float) else int(item_key)
        return random.Random(f"{self.seed}:{fault.index}:{key}:{salt}").random()

    def count(self, fault: ScheduledFault, effect: str, n: int = 1) -> None:
        """Note what a fault did (``scans_dropped``, ``frames_delayed``...) for the bench's log."""
        with self._lock:
            fault.effects[effect] += n

    def report(self) -> list[dict[str, Any]]:
        """Every fault as scheduled with what it did (the result's ``faults`` list)."""
        with self._lock:
            return [fault.as_dict() for fault in self.faults]
