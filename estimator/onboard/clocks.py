"""Device reboots seen in device time: a device clock that steps back has restarted, so the device rebooted.

The onboard judges only from what a real device shows. The LRF stamps each scan with its 24-bit ms
counter and the motor drivers stamp each status with theirs (unwrapped by the drivers,
estimator/drivers/device_time.py); a device that reboots, or is power-cycled and comes back after a
reconnect, starts that counter again near zero, so its next time is earlier than the last one. The
unwrapper keeps a small step back a step back, so a restart shows as a step back of the time the
device had been up. A step back by more than ``REBOOT_STEP_S`` is a reboot: nothing of that device
from the step on is mixed into the timeline, and the run ends with exit 3 naming the reboot first
(OnboardApp.step). Smaller steps back (a duplicated or delayed scan) stay out-of-order lines.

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

DEVICE_NAMES: dict[object, str] = {"lrf": "lrf", TiltSample: "tilt motor driver",
                                   WheelSample: "wheel motor drivers"}
"""The clocked streams and the device each names: the LRF's lines and the motor drivers' samples (the
AMU's samples take the bus time from the motor statuses: no clock of their own)."""


@dataclass(frozen=True)
class Reboot:
    """A device whose clock restarted: which, when (onboard and device time), and the times around it."""

    device: str
    t_onboard_s: float
    last_t_s: float
    t_s: float

    def message(self) -> str:
        """The cause line of the summary, the reboot first."""
        return (f"{self.device} rebooted: its clock restarted at onboard t={self.t_onboard_s:.3f} s "
                f"(device time {self.last_t_s:.3f} s, then {self.t_s:.3f} s); nothing after it is "
                f"used (rejected: {REJECT_REASON}); the run ends here, the timeline is not rebuilt "
                "across a reboot")

    def as_dict(self) -> dict[str, object]:
        """The reboot as a fault of the summary."""
        return {"kind": "rebooted", "device": self.device, "t_onboard_s": round(self.t_onboard_s, 3),
                "device_t_before_s": self.last_t_s, "device_t_after_s": self.t_s}


class DeviceClocks:
    """The last device time of each stream; ``cut`` stops a poll's lines and samples at a restart."""

    def __init__(self, onboard_s: Callable[[], float], step_s: float = REBOOT_STEP_S) -> None:
        self.onboard_s = onboard_s
        self.step_s = float(step_s)
        self.last: dict[object, float] = {}
        self.reboot: Reboot | None = None
        """The first reboot seen (None while every clock runs on)."""

    def _restarted(self, key: object, t_s: float) -> bool:
        last = self.last.get(key)
        if last is not None and t_s < last - self.step_s:
            self.reboot = Reboot(DEVICE_NAMES.get(key, str(key)), self.onboard_s(), last, float(t_s))
            return True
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
