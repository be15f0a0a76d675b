"""Device reboots seen in device time: a device clock that steps back has restarted, so the device rebooted.

The onboard judges only from what a real device shows. The LRF stamps each scan with its 24-bit ms
counter and the motor drivers stamp each status with theirs (unwrapped by the drivers,
estimator/drivers/device_time.py); a device that reboots, or is power-cycled and comes back after a
reconnect, starts that counter again near zero, so its next time is earlier than the last one. The
unwrapper keeps a small step back a step back, so a restart shows as a step back of the time the
device had been up. A step back by more than ``REBOOT_STEP_S`` is a reboot: nothing of that device
from the step on is mixed into the timeline, and the run ends with exit 3 naming the reboot first
(OnboardApp.step). Smaller steps back (a duplicated or delayed scan) stay out-of-order lines.

A clock that jumps forward by more than ``JUMP_S`` beyond the other devices' clock from one line (or
status) to the next is a ``clock_jump``: during a real outage of the LRF the motor drivers' clock (the
bus time) runs on as far as the LRF's gap, a jumped counter leaps ahead of it (the LRF is judged by the
bus time, the motor drivers by the LRF's time; a stream whose reference did not advance meanwhile is not
judged). Judged in device time only, it holds at any pace of the bench. It is handled as a reboot:
nothing of that device from the jump on is used (rejected ``clock_jump``) and the run ends with exit 3
naming it.

Rebuilding the timeline and the reference map after a reboot (a second clock epoch) is not done: a
run that sees a reboot ends there with the results up to it. The AMU's frames carry no time, so its
reboot is seen as its silence (estimator/onboard/watchdog.py: a rebooted AMU waits for its start).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

from estimator.protocols.samples import ScanLine, TiltSample, WheelSample

_S = TypeVar("_S")

REBOOT_STEP_S = 1.0
"""A device time earlier than the device's last one by more than this (s) is a restarted clock."""
REJECT_REASON = "device_rebooted"
"""Reason counted for the lines and samples of a device after its clock restarted."""
JUMP_S = 1.0
"""A device's time step longer than its reference clock's step by more than this (s) is a jumped clock."""
JUMP_REASON = "clock_jump"
"""Reason counted for the lines and samples of a device after its clock jumped forward."""

DEVICE_NAMES: dict[object, str] = {"lrf": "lrf", TiltSample: "tilt motor driver",
                                   WheelSample: "wheel motor drivers"}
"""The clocked streams and the device each names: the LRF's lines and the motor drivers' samples (the
AMU's samples take the bus time from the motor statuses: no clock of their own)."""


@dataclass(frozen=True)
class Reboot:
    """A device whose clock restarted (or jumped): which, when (onboard, device time), the times around it."""

    device: str
    t_onboard_s: float
    last_t_s: float
    t_s: float
    kind: str = "rebooted"
    """``rebooted`` (the clock stepped back) or ``clock_jump`` (it jumped forward)."""

    @property
    def reason(self) -> str:
        """The reject reason of what came after it."""
        return REJECT_REASON if self.kind == "rebooted" else JUMP_REASON

    def message(self) -> str:
        """The cause line of the summary, the reboot (or jump) first."""
        if self.kind == "rebooted":
            what, tail = "rebooted: its clock restarted", "the timeline is not rebuilt across a reboot"
        else:
            what, tail = "clock jumped forward", "a jumped clock is not mixed into one timeline"
        return (f"{self.device} {what} at onboard t={self.t_onboard_s:.3f} s "
                f"(device time {self.last_t_s:.3f} s, then {self.t_s:.3f} s); nothing after it is "
                f"used (rejected: {self.reason}); the run ends here, {tail}")

    def as_dict(self) -> dict[str, object]:
        """The reboot as a fault of the summary."""
        t = round(self.t_onboard_s, 3)
        return {"kind": self.kind, "device": self.device, "t_onboard_s": t, "last_onboard_s": t, "count": 1,
                "device_t_before_s": self.last_t_s, "device_t_after_s": self.t_s}


class DeviceClocks:
    """The last device time of each stream; ``cut`` stops a poll's lines and samples at a restart."""

    def __init__(self, onboard_s: Callable[[], float], step_s: float = REBOOT_STEP_S,
                 jump_s: float = JUMP_S) -> None:
        self.onboard_s = onboard_s
        self.step_s = float(step_s)
        self.jump_s = float(jump_s)
        self.last: dict[object, float] = {}
        self.reference_at_last: dict[object, float | None] = {}
        """The reference clock's time when each stream's latest data came."""
        self.reboot: Reboot | None = None
        """The first reboot or clock jump seen (None while every clock runs on)."""

    def _reference(self, key: object) -> float | None:
        """The other devices' clock: the bus time (motor drivers) for the LRF, the LRF's for the drivers."""
        others = [t for k, t in self.last.items() if (k == "lrf") != (key == "lrf")]
        return max(others) if others else None

    def _jumped(self, key: object, last: float, t_s: float) -> bool:
        then, now = self.reference_at_last.get(key), self._reference(key)
        if then is None or now is None or now <= then:
            return False  # no reference, or it stood still: not judged
        return (t_s - last) - (now - then) > self.jump_s

    def _restarted(self, key: object, t_s: float) -> bool:
        last = self.last.get(key)
        kind = None
        if last is not None and t_s < last - self.step_s:
            kind = "rebooted"
        elif last is not None and t_s > last + self.jump_s and self._jumped(key, last, t_s):
            kind = "clock_jump"
        if kind is not None:
            assert last is not None
            self.reboot = Reboot(DEVICE_NAMES.get(key, str(key)), self.onboard_s(), last, float(t_s), kind)
            return True
        if last is None or t_s >= last:
            self.reference_at_last[key] = self._reference(key)
        self.last[key] = t_s if last is None else max(last, t_s)
        return False

    def cut_lines(self, lines: Sequence[ScanLine]) -> tuple[list[ScanLine], int]:
        """The lines before the LRF's clock restarted (all while it runs on), and how many were cut."""
        if self.reboot is not None:
            return [], len(lines)
        for i, line in enumerate(lines):
            if self._restarted("lrf", line.t_s):
                return list(lines[:i]), len(lines) - i
        return list(lines), 0

    def cut_samples(self, samples: Sequence[_S]) -> tuple[list[_S], int]:
        """The samples before a motor driver's clock restarted, and how many were cut (the poll's rest)."""
        if self.reboot is not None:
            return [], len(samples)
        for i, sample in enumerate(samples):
            t_s, kind = getattr(sample, "t_s", None), type(sample)
            if kind in DEVICE_NAMES and isinstance(t_s, int | float) and self._restarted(kind, t_s):
                return list(samples[:i]), len(samples) - i
        return list(samples), 0
