"""Device silence watches of the onboard program: a device that delivers nothing for too long is a fault.

Data time is device time only; the bus's and the serial AMU's watches use the host's monotonic clock for
one purpose, to notice a device that has stopped talking (device time cannot advance then). The AMU on
the CAN bus is watched in device time instead: while the motor drivers report, their statuses' clock
advances, and the AMU silent over ``[attitude] device_silence_s`` of it is a fault whatever the host's
load (a host stall stops every clock together). A silent device ends the run with a complete summary
saying which device, and ``rover-onboard`` exits 3.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from estimator.errors import DeviceTimeout
from estimator.onboard.config import OnboardConfig
from estimator.protocols.samples import AttitudeSample, TiltSample, WheelSample

BUS_GAP_S = 0.5
"""A step of the motor statuses' device time longer than this is the bus's own gap (a port away, frames
lost), not time in which the AMU was heard to be silent: it is not counted (the statuses' period: 20 ms)."""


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


class DeviceTimeSilence:
    """DeviceTimeout from ``check`` once the motor statuses' device time has advanced ``limit_s`` past the
    last attitude sample (or the first status, before any attitude sample), counting only the steps of
    that clock up to ``BUS_GAP_S`` (a longer one: the whole bus was away, so the AMU was not heard silent).

    Only the samples that arrive count, in their order, so a host that stalls (frames waiting in the port)
    or runs behind never trips it.
    """

    def __init__(self, what: str, limit_s: float) -> None:
        self.what = what
        self.limit_s = float(limit_s)
        self.quiet_s = 0.0
        """Device seconds of the motor statuses' clock since the last attitude sample."""
        self.received = 0
        self._bus_t: float | None = None

    def fed(self, samples: Iterable[object]) -> None:
        """Samples of one poll, in their order: an attitude sample resets the silence, a status moves it."""
        for sample in samples:
            if isinstance(sample, AttitudeSample):
                self.received += 1
                self.quiet_s = 0.0
            elif isinstance(sample, TiltSample | WheelSample):
                self._status(sample.t_s)

    def _status(self, t_s: float) -> None:
        """One motor status at device time ``t_s``: its clock's step since the latest one is silence."""
        last = self._bus_t
        if last is None or t_s > last:
            step = 0.0 if last is None else t_s - last
            self.quiet_s += step if step <= BUS_GAP_S else 0.0
            self._bus_t = t_s

    def check(self) -> None:
        """Raise DeviceTimeout naming the AMU when it has been silent too long in the motors' device time."""
        if self.quiet_s > self.limit_s:
            seen = "nothing ever" if self.received == 0 else f"{self.received} samples, then nothing"
            raise DeviceTimeout(f"{self.what}: silent for {self.quiet_s:.1f} s of device time while the "
                                f"motor drivers report (limit {self.limit_s:g} s; {seen} received)")


def device_watches(cfg: OnboardConfig, can_name: str,
                   monotonic: Callable[[], float] = time.monotonic) -> list[SilenceWatch | DeviceTimeSilence]:
    """The watches of a config: the CAN bus's motor statuses, and the AMU (on the bus or its own port).

    The AMU on the CAN bus is held to ``[attitude] device_silence_s`` of the motor statuses' device time:
    its frames 0x041..0x043 missing (never started, stopped, or a rebooted AMU deaf to its start) while the
    motor drivers still report is a device fault, not a run that used no line.
    """
    watches: list[SilenceWatch | DeviceTimeSilence] = [
        SilenceWatch(f"can: {can_name}: no motor status frames", cfg.can.silence_s,
                     lambda s: not isinstance(s, AttitudeSample), monotonic)]
    if cfg.attitude.interface == "can":
        watches.append(DeviceTimeSilence(f"amu: {can_name}: no attitude frames (0x041..0x043)",
                                         cfg.attitude.device_silence_s))
    if cfg.attitude.interface == "serial":
        watches.append(SilenceWatch(f"attitude: {cfg.attitude.url}: no AMU text lines",
                                    cfg.attitude.silence_s, lambda s: isinstance(s, AttitudeSample),
                                    monotonic))
    return watches
