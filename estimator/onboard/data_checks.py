"""What the onboard does with each kind of bad data: the stated behaviour and the time to notice it.

The onboard judges only from what arrives on the wire. Unusable data is flagged or skipped with a
reason, never fed to the pipeline, the slip stage or its alarms; every LRF line ends in one bucket of
the summary's ``line_accounting`` (estimator/onboard/accounting.py). Device time: the devices' own
clocks; onboard time: the app's monotonic clock (when it saw the fault).

======================  =====================================================  ==========================
Fault (what arrives)    What the onboard does                                  Time to notice
======================  =====================================================  ==========================
scan lost on the wire   a gap in the SCIP timestamps: its slots counted        at the next line
                        ``lost`` (fault ``lines_lost``)
scan bit-flipped        reply dropped: ``checksum`` (or ``undecodable``: the   at once (that reply)
                        echo flipped), fills a gap slot, never used
scan truncated          reply dropped: ``truncated``                           at once
0M (unstable) answer    reply dropped: ``unstable``                            at once
scan duplicated         the second line of a slot (same timestamp) rejected    at once
                        ``duplicate``
stuck mirror            a line with the identical ranges as the scan before    at once (the 2nd scan)
                        (>= ``REPEAT_MIN_VALID`` valid steps) while the tilt
                        moved by > ``REPEAT_TILT_DEG``: rejected
                        ``repeated_scan``; not detectable while the tilt
                        stands (a still scene repeats in a noise-free world)
no-echo burst (rain,    a line whose error codes lying between valid ranges    at once
dust)                   nearer than ``NO_ECHO_NEAR_MM`` (holes; a grazing
                        floor flickers at the range limit) exceed
                        ``NO_ECHO_FRACTION`` (0.25) of its steps, or whose
                        holes of 1-2 steps (speckle) exceed
                        ``SPECKLE_FRACTION`` (0.05; rain that drops 10 % of
                        the echoes gives 0.12):
                        rejected ``no_echo``; fewer holes: the line is used
                        (its error steps are never placed as points)
AMU stuck               once the AMU has shown its noise (``NOISE_ARM``        ``STUCK_S`` (0.5 s)
                        frames in a row each differing from the one before),
                        identical frames for longer than ``STUCK_S``: the
                        samples flagged ``amu_stuck`` (not fed) until one
                        differs; lines over them rejected
                        ``attitude_flagged``. A noise-free AMU (the bench's
                        default) never arms this check
AMU spike               a sample whose roll, pitch or yaw moved faster than    at once (one 20 ms period)
                        ``MAX_RATE_DEG_S`` since the last sample used:
                        rejected ``amu_spike`` (not fed); lines over it
                        rejected ``attitude_flagged``; a jump that holds for
                        ``STEP_HOLD`` samples is taken as real (``amu_step``)
AMU silent / rebooted   after ``AMU_RESTART_S`` (1 s) without an attitude      1 s (restart, onboard
                        sample (or none since the bus's first statuses: a      time); ``[attitude]
                        start command lost on the bus) while the motor drivers
                        report, the AMU start is re-sent, once per             device_silence_s`` (3 s)
                        ``AMU_RESTART_S`` (fault ``amu_restarted``); still     of the motor statuses'
                        silent over ``device_silence_s`` of the motor          device time to end
                        statuses' device time (estimator/onboard/
                        watchdog.py: a host stall stops every clock, a bus
                        away is not counted): exit 3 naming the AMU, fault
                        ``silent`` device ``amu``
CAN data gap (adapter   a line whose attitude, tilt or wheel samples around    when the bus is back
away, frames lost)      it lie more than the pipeline's ``max_data_gap_s``     (its samples after the
                        (0.25 s) apart is rejected ``data_gap`` (fault         gap arrive)
                        ``data_gap``, device ``can``), never interpolated
                        across the gap; the slip stage restarts its filter
                        (and commanded-speed window) at the next line
device clock back > 1 s a reboot: nothing after it is used                     at its first line/status
                        (``device_rebooted``), exit 3 naming the reboot
                        (estimator/onboard/clocks.py)
device clock forward    a step longer by > ``JUMP_S`` (1 s) than the other     at its first line/status
> 1 s                   devices' clock's step meanwhile: fault
                        ``clock_jump``, nothing after it used (rejected
                        ``clock_jump``), exit 3 naming it
LRF connection reset,   the driver reopens the port, re-sends QT, PP, BM and   the driver's backoff
pty gone and back       MD (the stream re-armed); the scans meanwhile are      (0.05..1 s) after it is
                        counted ``lost``; fault ``port_lost``                  back
CAN adapter gone and    the bus is reopened and the AMU start re-sent;         the bus's backoff
back                    fault ``port_lost``                                    (0.05..1 s)
======================  =====================================================  ==========================
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np

from estimator.protocols.samples import LRF_DMIN_MM, LRF_STEPS, AttitudeSample, ScanLine

NO_ECHO_FRACTION = 0.25
"""A line whose holes (error codes between valid ranges) exceed this fraction of its steps is a burst (the
bench's rocky terrain shows at most 0.11: rays through its gaps find nothing)."""
SPECKLE_FRACTION = 0.05
"""...as is a line whose speckle (holes of at most ``SPECKLE_STEPS`` steps) exceeds this fraction (none
on the bench's terrain; rain dropping 10 % of the echoes gives 0.12)."""
SPECKLE_STEPS = 2
"""The longest hole that counts as speckle."""
NO_ECHO_NEAR_MM = 20000
"""Holes count only between valid ranges nearer than this (two thirds of the UXM-30LX-EW's 30 m): at the
range limit a grazing floor's echoes fade in and out with the noise, which is no rain."""
REPEAT_MIN_VALID = LRF_STEPS // 10
"""Valid steps a line needs to be judged a repeat (an all-sky line repeats in any world)."""
REPEAT_TILT_DEG = 0.05
"""Tilt change (deg) between two scans above which the scene must have changed."""
STUCK_S = 0.5
"""Identical AMU frames for longer than this (device s) are a stuck sensor (once it has shown noise)."""
NOISE_ARM = 25
"""Consecutive AMU frames each differing from the one before that show the sensor's noise (0.5 s)."""
MAX_RATE_DEG_S = 500.0
"""Fastest attitude change (deg/s) the onboard takes as real: 10 deg in one 20 ms period. A rover body
turns far slower; the limit sits above the bench's attitude-error model too (Table 3's +-3 deg uniform
draw, one per line, steps by up to 6 deg between two samples), so that only a spike trips it."""
AMU_PERIOD_S = 0.02
"""The AMU's output period (50 Hz): the shortest interval a spike is judged over."""
STEP_HOLD = 3
"""Samples in a row that agree with a jump (within one period's change) make it real."""
AMU_RESTART_S = 1.0
"""Onboard seconds without an attitude sample before the AMU start is re-sent (then once per this)."""
ATTITUDE_WAIT_S = 0.25
"""Device seconds a line waits for its attitude samples to be checked before it is routed anyway."""

NO_ECHO = "no_echo"
REPEATED_SCAN = "repeated_scan"
ATTITUDE_FLAGGED = "attitude_flagged"
AMU_STUCK = "amu_stuck"
AMU_SPIKE = "amu_spike"


def hole_fractions(ranges_mm: np.ndarray) -> tuple[float, float]:
    """The fractions of a line's steps that are holes (error codes between two valid ranges nearer than
    ``NO_ECHO_NEAR_MM``, the nearest valid step on each side) and speckle (holes of at most
    ``SPECKLE_STEPS`` steps)."""
    ranges = np.asarray(ranges_mm)
    valid = ranges >= LRF_DMIN_MM
    n = len(valid)
    if n == 0 or not valid.any():
        return 0.0, 0.0
    idx = np.flatnonzero(valid)
    before, after = idx[:-1], idx[1:]
    length = after - before - 1
    near = (length > 0) & (ranges[before] < NO_ECHO_NEAR_MM) & (ranges[after] < NO_ECHO_NEAR_MM)
    holes = int(length[near].sum())
    speckle = int(length[near & (length <= SPECKLE_STEPS)].sum())
    return holes / n, speckle / n


def hole_fraction(ranges_mm: np.ndarray) -> float:
    """The fraction of a line's steps that are holes (``hole_fractions``)."""
    return hole_fractions(ranges_mm)[0]


def no_echo_burst(ranges_mm: np.ndarray) -> bool:
    """True for a line of rain or dust: too many holes, or too much speckle."""
    holes, speckle = hole_fractions(ranges_mm)
    return holes > NO_ECHO_FRACTION or speckle > SPECKLE_FRACTION


class LineChecks:
    """The per-line checks of the LRF stream: a no-echo burst, a repeated scan (stuck mirror)."""

    def __init__(self) -> None:
        self._previous: ScanLine | None = None
        self._previous_tilt: float | None = None

    def judge(self, line: ScanLine, tilt_rad: float | None) -> str | None:
        """None for a usable line, else the reason to reject it; ``tilt_rad`` is the latest tilt known."""
        previous, previous_tilt = self._previous, self._previous_tilt
        self._previous, self._previous_tilt = line, tilt_rad
        ranges = np.asarray(line.ranges_mm)
        if previous is not None and self._repeats(previous, ranges, previous_tilt, tilt_rad):
            return REPEATED_SCAN
        if no_echo_burst(ranges):
            return NO_ECHO
        return None

    @staticmethod
    def _repeats(previous: ScanLine, ranges: np.ndarray, tilt0: float | None, tilt1: float | None) -> bool:
        if tilt0 is None or tilt1 is None or abs(math.degrees(tilt1 - tilt0)) <= REPEAT_TILT_DEG:
            return False
        before = np.asarray(previous.ranges_mm)
        return (before.shape == ranges.shape and int((ranges >= LRF_DMIN_MM).sum()) >= REPEAT_MIN_VALID
                and bool(np.array_equal(before, ranges)))


def _values(sample: AttitudeSample) -> tuple[float, ...]:
    return (sample.roll_rad, sample.pitch_rad, sample.yaw_rad, sample.roll_rate, sample.pitch_rate,
            sample.yaw_rate)


def _angle_step_deg(a: AttitudeSample, b: AttitudeSample) -> float:
    """The largest change of roll, pitch or yaw (deg) from a to b, the short way round."""
    steps = (b.roll_rad - a.roll_rad, b.pitch_rad - a.pitch_rad, b.yaw_rad - a.yaw_rad)
    return max(abs(math.degrees(math.remainder(d, 2 * math.pi))) for d in steps)


class AttitudeChecks:
    """The AMU's samples judged one by one: None to use one, else ``amu_stuck`` or ``amu_spike``.

    ``events`` collects the kinds seen (``amu_stuck``, ``amu_spike``, ``amu_step``) for the fault log.
    """

    def __init__(self, seen: Callable[[str], None] = lambda kind: None) -> None:
        self.seen = seen
        self._last: AttitudeSample | None = None
        """The latest sample received."""
        self._used: AttitudeSample | None = None
        """The latest sample used (not rejected as a spike)."""
        self._changing = 0
        self.armed = False
        """True once the AMU has shown its noise (the stuck check is on)."""
        self._same_since: float | None = None
        self._jump: deque[AttitudeSample] = deque(maxlen=STEP_HOLD)

    def judge(self, sample: AttitudeSample) -> str | None:
        """None for a usable sample, else the reason it is flagged."""
        stuck = self._stuck(sample)
        if stuck is not None:
            return stuck
        return self._spike(sample)

    def _stuck(self, sample: AttitudeSample) -> str | None:
        last, self._last = self._last, sample
        if last is None or _values(last) != _values(sample):
            self._same_since = None
            self._changing = self._changing + 1 if last is not None else 0
            self.armed = self.armed or self._changing >= NOISE_ARM
            return None
        self._changing = 0
        if self._same_since is None:
            self._same_since = last.t_s
        if self.armed and sample.t_s - self._same_since > STUCK_S:
            self.seen(AMU_STUCK)
            return AMU_STUCK
        return None

    def _spike(self, sample: AttitudeSample) -> str | None:
        used = self._used
        if used is None or self._plausible(used, sample):
            self._used = sample
            self._jump.clear()
            return None
        if self._jump and not self._plausible(self._jump[-1], sample):
            self._jump.clear()
        self._jump.append(sample)
        if len(self._jump) >= STEP_HOLD:  # the new level holds: a real change, not a spike
            self.seen("amu_step")
            self._used = sample
            self._jump.clear()
            return None
        self.seen(AMU_SPIKE)
        return AMU_SPIKE

    @staticmethod
    def _plausible(a: AttitudeSample, b: AttitudeSample) -> bool:
        dt = max(abs(b.t_s - a.t_s), AMU_PERIOD_S)
        return _angle_step_deg(a, b) <= MAX_RATE_DEG_S * dt


class FlaggedTimes:
    """Device times of the attitude samples flagged (bounded): a line over one of them is rejected."""

    def __init__(self, maxlen: int = 4096) -> None:
        self._t: deque[float] = deque(maxlen=maxlen)
        self.checked_until_s = -math.inf
        """The latest attitude sample time judged (flagged or not)."""

    def judged(self, t_s: float, flagged: bool) -> None:
        """One attitude sample judged."""
        self.checked_until_s = max(self.checked_until_s, t_s)
        if flagged:
            self._t.append(t_s)

    def overlaps(self, t0_s: float, t1_s: float) -> bool:
        """True when a flagged sample lies within one AMU period of [t0_s, t1_s] (it would pair the line)."""
        lo, hi = t0_s - AMU_PERIOD_S, t1_s + AMU_PERIOD_S
        for t in reversed(self._t):
            if lo <= t <= hi:
                return True
            if t < lo - 1.0:  # older ones are older still (the AMU's time only grows)
                return False
        return False


class AmuKeeper:
    """Re-sends the AMU start when its samples stop (a rebooted AMU waits for it), once per interval."""

    def __init__(self, start: Callable[[], None], onboard_s: Callable[[], float],
                 seen: Callable[[str], None] = lambda kind: None, after_s: float = AMU_RESTART_S) -> None:
        self.start = start
        self.onboard_s = onboard_s
        self.seen = seen
        self.after_s = float(after_s)
        self._last_s: float | None = None
        self.restarts = 0

    def fed(self, attitude_samples: int, other_samples: int) -> None:
        """After a poll with ``attitude_samples`` AMU samples and ``other_samples`` motor samples: re-send
        the start when it is due (only while the bus delivers: a bus that is away is its driver's to reopen,
        and the driver re-sends the start itself when it is back)."""
        now = self.onboard_s()
        if attitude_samples:
            self._last_s = now
            return
        if other_samples and self._last_s is None:  # none yet: counted from the bus's first statuses, so
            self._last_s = now                       # that a start command lost on the bus is sent again
        if other_samples and self._last_s is not None and now - self._last_s > self.after_s:
            self._last_s = now  # the next try one interval later
            self.restarts += 1
            self.seen("amu_restarted")
            self.start()
