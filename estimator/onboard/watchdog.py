"""Device silence watches of the onboard program: a device that delivers nothing for too long is a fault.

Data time is device time only; these watches use the host's monotonic clock for one purpose, to
notice a device that has stopped talking (device time cannot advance then). A silent device ends the
run with a complete summary saying which device, and ``rover-onboard`` exits 3.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from estimator.errors import DeviceTimeout
from estimator.onboard.config import OnboardConfig
from estimator.protocols.samples import AttitudeSample


class SilenceWatch:
    """DeviceTimeout from ``check`` once ``limit_s`` of wall time pass without ``fed`` seeing a sample.

    Only a poll that found nothing can prove silence, and only up to its own time: after the program
    was busy for a while (say, building its reference map), the next poll finds the frames that
    waited in the port's buffer.
    """

    def __init__(self, what: str, limit_s: float, accepts: Callable[[object], bool],
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self.what = what
        self.limit_s = float(limit_s)
        self.accepts = accepts
        self._monotonic = monotonic
        self._last = monotonic()
        self._empty_at: float | None = None
        self.received = 0

    def fed(self, samples: Iterable[object]) -> None:
        """Samples of one poll; those this watch accepts reset it."""
        n = sum(1 for s in samples if self.accepts(s))
        self._empty_at = None if n else self._monotonic()
        if n:
            self.received += n
            self._last = self._monotonic()

    def check(self) -> None:
        """Raise DeviceTimeout naming the device when it has been silent too long.

        The silence is measured up to the last poll that found nothing, not up to now: a pass busy
        after that poll (a backlog of lines) says nothing of the device.
        """
        if self._empty_at is None:
            return
        quiet = self._empty_at - self._last
        if quiet > self.limit_s:
            seen = "nothing ever" if self.received == 0 else f"{self.received} samples, then nothing"
            raise DeviceTimeout(f"{self.what}: silent for {quiet:.1f} s (limit {self.limit_s:g} s; "
                                f"{seen} received)")


def device_watches(cfg: OnboardConfig, can_name: str,
                   monotonic: Callable[[], float] = time.monotonic) -> list[SilenceWatch]:
    """The watches of a config: the CAN bus's motor statuses, and the AMU (on the bus or its own port).

    The AMU on the CAN bus is held to the bus's limit (``[can] silence_s``): its frames 0x041..0x043
    missing (never started, stopped, or a rebooted AMU waiting for its start) while the motor drivers
    still report is a device fault, not a run that used no line.
    """
    watches = [SilenceWatch(f"can: {can_name}: no motor status frames", cfg.can.silence_s,
                            lambda s: not isinstance(s, AttitudeSample), monotonic)]
    if cfg.attitude.interface == "can":
        watches.append(SilenceWatch(f"amu: {can_name}: no attitude frames (0x041..0x043)", cfg.can.silence_s,
                                    lambda s: isinstance(s, AttitudeSample), monotonic))
    if cfg.attitude.interface == "serial":
        watches.append(SilenceWatch(f"attitude: {cfg.attitude.url}: no AMU text lines",
                                    cfg.attitude.silence_s, lambda s: isinstance(s, AttitudeSample),
                                    monotonic))
    return watches
