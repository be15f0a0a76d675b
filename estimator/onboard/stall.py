"""A motor driver that stands while the onboard commands it to move is stalled: the tilt and each wheel.

The motor statuses (motors.dbc) have no stall bit: a stalled driver shows only as its reported position
standing while the onboard commands motion (state MOVING). Judged on the statuses' device time:

- tilt: commanded to a target it is not at (farther than ``[plan] tolerance_deg``), its reported angle
  moves less than ``TILT_STALL_DEG`` (or a quarter of what the commanded rate gives in ``STALL_S``, if
  that is less) within ``STALL_S`` of device time, counted from the command to that target (a re-sent
  command does not restart the count) or from the last motion, whichever is later;
- wheel: commanded a speed other than 0, its encoder advances less than ``WHEEL_STALL_FRACTION`` of the
  counts that speed gives in ``STALL_S``, within ``STALL_S`` from the command or the last such advance.

While a wheel is stalled its counts are left out of the odometry (``usable``: the mean of the others).
``STALL_S`` (0.3 s) holds for a motor that has moved under its command (it got it) and then stands; one
that has not moved since its command is given ``NOT_STARTED_S`` (1 s), for a command lost on the bus is
sent again at ``[plan] command_retry_s`` (0.5 s) and the motor then starts.

Never judged: a tilt standing at its target, a wheel commanded 0 (a stand, held wheels), before the first
status after a command (start-up). Each stall is a fault ``stalled`` of device ``tilt`` or
``wheel_<FL|FR|RL|RR>`` (onboard time: when the onboard saw it); it ends when the position moves again.
A command lost on the bus looks the same until it is re-sent (the tilt's retry, ``WheelRetry``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import TypeVar

from estimator.constants import WHEEL_NAMES
from estimator.protocols.samples import TiltSample, WheelSample

STALL_S = 0.3
"""Device seconds a motor that has moved under its command may stand before it is stalled (notice within
1 s with the onboard's lag, and with a bench whose simulated time runs at half the wall clock's pace; a
moving tilt passes 2.1 deg in it at 7 deg/s, a wheel at 2 cm/s 43 encoder counts, 15 statuses)."""
NOT_STARTED_S = 1.0
"""Device seconds a motor that has not moved since its command may stand before it is stalled: it may not
have got the command (a frame lost on the bus), which is sent again after ``[plan] command_retry_s``
(0.5 s) first."""
TILT_STALL_DEG = 0.05
"""The tilt moving less than this (deg) within ``STALL_S`` stands (the status's resolution: 0.01 deg)."""
WHEEL_STALL_FRACTION = 0.25
"""A wheel advancing less than this fraction of its commanded counts within ``STALL_S`` stands."""
MIN_WHEEL_COUNTS = 2.0
"""A speed whose ``STALL_S`` of counts, times the fraction, is below this many counts is not judged."""
STALLED = "stalled"
T = TypeVar("T")


@dataclass
class _Standing:
    """One motor's anchor: the position and device time it was last seen moving from, and its state."""

    t_s: float
    position: float
    moved: bool = False
    """True when the motor moved to this position under its current command (it got the command)."""
    stalled: bool = False

    def due(self, t_s: float, commanded_s: float) -> bool:
        """True once it has stood long enough at ``t_s`` to be stalled (and is not yet)."""
        limit = STALL_S if self.moved else NOT_STARTED_S
        return not self.stalled and t_s - max(self.t_s, commanded_s) >= limit - 1e-9


class TiltStall:
    """The tilt's stall check: ``command`` at each tilt command, ``sample`` at each tilt status."""

    def __init__(self, tolerance_deg: float, seen: Callable[[], None]) -> None:
        self.tolerance_deg = float(tolerance_deg)
        self.seen = seen
        self.target_deg: float | None = None
        self._need_deg = TILT_STALL_DEG
        self._commanded_s = -math.inf
        self._anchor: _Standing | None = None
        self.stalls = 0

    @property
    def stalled(self) -> bool:
        """True while the tilt is found stalled."""
        return self._anchor is not None and self._anchor.stalled

    def command(self, target_deg: float, rate_deg_s: float) -> None:
        """A tilt command, sent now (its device time: ``stamp``); the same target again keeps its count."""
        if self.target_deg is not None and abs(target_deg - self.target_deg) <= 1e-9:
            return
        self.target_deg = float(target_deg)
        self._need_deg = min(TILT_STALL_DEG, 0.25 * abs(rate_deg_s) * STALL_S)
        self._commanded_s = math.inf
        if self._anchor is not None and not self._anchor.stalled:
            self._anchor = None

    def stamp(self, t_s: float) -> None:
        """The device time of a command sent before the poll whose newest status is at ``t_s``."""
        if self._commanded_s == math.inf:
            self._commanded_s = t_s

    def sample(self, sample: TiltSample) -> None:
        """One tilt status: stalled once it has stood ``STALL_S`` short of its target."""
        angle = math.degrees(sample.tilt_rad)
        if self.target_deg is None or abs(angle - self.target_deg) <= self.tolerance_deg:
            self._anchor = None  # at its target (or never commanded): nothing to judge
            return
        anchor = self._anchor
        if anchor is None or abs(angle - anchor.position) >= self._need_deg:  # moving: a stall has ended
            self._anchor = _Standing(sample.t_s, angle, anchor is not None and sample.t_s > self._commanded_s)
            return
        if anchor.due(sample.t_s, self._commanded_s):
            anchor.stalled = True
            self.stalls += 1
            self.seen()


class WheelStall:
    """Each wheel's stall check: ``command`` at each drive command, ``sample`` at each wheel status set."""

    def __init__(self, counts_per_rev: int, wheel_radius_m: float, seen: Callable[[int], None]) -> None:
        self.counts_per_m = counts_per_rev / (2.0 * math.pi * wheel_radius_m)
        self.seen = seen
        self._need_counts = 0.0
        self._commanded_s = -math.inf
        self._anchors: dict[int, _Standing] = {}
        self._resent_s = -math.inf
        self.t_s = -math.inf
        """The latest wheel status time."""
        self.stalls = 0

    def stalled(self) -> list[int]:
        """The wheels (indices) found stalled now."""
        return sorted(i for i, a in self._anchors.items() if a.stalled)

    def resend_due(self, every_s: float) -> bool:
        """True when a commanded wheel has stood ``every_s`` since the command, its last motion or the last
        re-send (then once per ``every_s``): the drive command is to be sent again (one lost on the bus)."""
        since = max(self._commanded_s, self._resent_s)
        if not any(self.t_s - max(a.t_s, since) >= every_s - 1e-9 for a in self._anchors.values()):
            return False
        self._resent_s = self.t_s
        return True

    def command(self, speed_m_s: float) -> None:
        """The speed every wheel is commanded now (its device time: ``stamp``); 0 ends the judging."""
        need = WHEEL_STALL_FRACTION * abs(speed_m_s) * STALL_S * self.counts_per_m
        need = need if need >= MIN_WHEEL_COUNTS else 0.0
        if abs(need - self._need_counts) <= 1e-9:
            return
        self._need_counts = need
        self._commanded_s = math.inf
        self._anchors = {i: a for i, a in self._anchors.items() if a.stalled and self._need_counts}

    def stamp(self, t_s: float) -> None:
        """The device time of a command sent before the poll whose newest status is at ``t_s``."""
        if self._commanded_s == math.inf:
            self._commanded_s = t_s

    def sample(self, sample: WheelSample) -> None:
        """One set of wheel statuses: a wheel that stood ``STALL_S`` while commanded is stalled."""
        self.t_s = max(self.t_s, sample.t_s)
        if not self._need_counts:
            self._anchors.clear()
            return
        for wheel, counts in enumerate(sample.counts):
            if counts is not None:
                self._wheel(wheel, sample.t_s, float(counts))

    def _wheel(self, wheel: int, t_s: float, counts: float) -> None:
        anchor = self._anchors.get(wheel)
        if anchor is None or abs(counts - anchor.position) >= self._need_counts:
            self._anchors[wheel] = _Standing(t_s, counts, anchor is not None and t_s > self._commanded_s)
            return
        if anchor.due(t_s, self._commanded_s):
            anchor.stalled = True
            self.stalls += 1
            self.seen(wheel)


def wheel_device(wheel: int) -> str:
    """The fault's device name of a wheel: ``wheel_FL`` ..."""
    return f"wheel_{WHEEL_NAMES[wheel]}"


class StallWatch:
    """The tilt's and the wheels' stall checks of one run, fed by the app; faults into ``seen``.

    A command's device time is the newest motor status of the first poll after it was sent (``polled``),
    not the status being handled when it was sent: an onboard behind its stream (a backlog in the port)
    handles statuses measured before its command reached the driver, and those stand for good reason.
    """

    def __init__(self, tolerance_deg: float, counts_per_rev: int, wheel_radius_m: float,
                 seen: Callable[[str, str], None]) -> None:
        self.tilt = TiltStall(tolerance_deg, lambda: seen(STALLED, "tilt"))
        self.wheels = WheelStall(counts_per_rev, wheel_radius_m, lambda i: seen(STALLED, wheel_device(i)))

    def polled(self, samples: Iterable[object]) -> float | None:
        """One poll's samples, before they are handled: the commands sent before it get their time, the
        newest motor status's (returned; None for a poll without one)."""
        times = [s.t_s for s in samples if isinstance(s, TiltSample | WheelSample)]
        if not times:
            return None
        self.tilt.stamp(max(times))
        self.wheels.stamp(max(times))
        return max(times)

    def commanded_tilt(self, target_deg: float, rate_deg_s: float) -> None:
        """The onboard commanded the tilt."""
        self.tilt.command(target_deg, rate_deg_s)

    def commanded_wheels(self, speed_m_s: float) -> None:
        """The speed every wheel is commanded now (0 while held or in a stand)."""
        self.wheels.command(speed_m_s)

    def usable(self, sample: T) -> T:
        """The sample as the odometry takes it: a stalled wheel's counts left out (None, as a wheel that did
        not report), for an encoder that stands while its wheel is driven tells nothing of the travel."""
        stalled = self.wheels.stalled()
        if not stalled or not isinstance(sample, WheelSample):
            return sample
        counts = tuple(None if i in stalled else c for i, c in enumerate(sample.counts))
        return replace(sample, counts=counts)

    def sample(self, sample: object) -> None:
        """One decoded CAN sample (attitude samples are passed over)."""
        if isinstance(sample, TiltSample):
            self.tilt.sample(sample)
        elif isinstance(sample, WheelSample):
            self.wheels.sample(sample)
