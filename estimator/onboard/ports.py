"""What the onboard app's parts see of each other: the devices it drives, its counters, and the app as its
ground link sees it.

The devices are protocols (typing.Protocol): the real drivers (estimator.drivers), direct mode's
in-process devices and the tests' fakes all fit them without a common base class. The ground link
(ground/session.py) knows the app only as a ``GroundPort``: three commands and a status snapshot.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

from estimator.protocols.samples import AttitudeSample, ScanLine, TiltSample, WheelSample

Sample = AttitudeSample | TiltSample | WheelSample
"""A decoded sample of the CAN devices (or of the serial AMU)."""


class LrfDevice(Protocol):
    """The LRF driver as the app uses it (estimator.drivers.scip_driver.ScipDriver, or an in-process one)."""

    def start_stream(self, start: int, end: int, cluster: int, /) -> None:
        """Start streaming scan lines of steps start..end in clusters of ``cluster``."""

    def poll(self) -> Sequence[ScanLine]:
        """The lines completed since the last call."""

    def stop(self) -> None:
        """Stop the stream."""


class CanDevice(Protocol):
    """The CAN devices as the app uses them (estimator.drivers.can_devices.CanDevices, or in-process ones)."""

    def start_amu(self) -> None:
        """Start the attitude sensor's output."""

    def stop_amu(self) -> None:
        """Stop the attitude sensor's output."""

    def poll(self, timeout_s: float = 0.0) -> Sequence[Sample]:
        """The samples received since the last call (waiting up to ``timeout_s`` for the first)."""

    def command_tilt(self, target_deg: float, rate_deg_s: float, /) -> None:
        """Move the LRF tilt to ``target_deg`` at ``rate_deg_s``."""

    def command_wheels(self, speed_m_s: float, /) -> None:
        """Drive every fitted wheel at rim speed ``speed_m_s``."""


class DeviceWatch(Protocol):
    """A device silence watch (estimator.onboard.watchdog.SilenceWatch), fed by every poll."""

    def fed(self, samples: Iterable[object]) -> None:
        """The samples of one poll."""

    def check(self) -> None:
        """Raise DeviceTimeout when the device has been silent too long."""


@dataclass
class Counters:
    """The main loop's counts of lines and samples (summary.json and the telemetry's counter packets)."""

    lines_received: int = 0
    lines_fed: int = 0
    """Lines given to the pipeline (received in a sweep while scanning)."""
    lines_outside_sweeps: int = 0
    lines_scanning_off: int = 0
    device_errors: int = 0
    samples: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counts by name."""
        return asdict(self)


@dataclass(frozen=True)
class OnboardStatus:
    """A snapshot of the running app for the ground's counter packets (scan_lines, device_health)."""

    counters: Counters
    pipeline: Mapping[str, int]
    """The pipeline's statistics (lines processed, dropped early / at overflow / at flush, ...)."""
    lines_lost: int
    lines_out_of_order: int
    lrf_stats: Mapping[str, Any] = field(default_factory=dict)
    can_stats: Mapping[str, Any] = field(default_factory=dict)
    wheels_held: bool = False
    scanning: bool = True
    faults: int = 0
    """Faults seen so far (each occurrence of each kind)."""
    last_fault: str = ""
    """The kind of the fault seen last."""
    accounting: Mapping[str, Any] = field(default_factory=dict)
    """The line accounting so far (OnboardApp.line_accounting)."""


class GroundPort(Protocol):
    """The onboard app as its ground link sees it: what the commands do, and its status.

    Each command returns '' when done, else why it does not apply now (refused as not applicable).
    """

    def hold_wheels(self, hold: bool) -> str:
        """stop_wheels (True) / resume (False)."""

    def set_scanning(self, on: bool) -> str:
        """set_scanning: the LRF stream off (False) or on again (True)."""

    def new_reference(self) -> str:
        """new_reference: a new standing reference sweep and reference map."""

    def status(self) -> OnboardStatus:
        """The counters and states the telemetry reports."""
