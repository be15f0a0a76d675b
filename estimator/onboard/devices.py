"""The onboard program's devices, opened from its config: the LRF, the CAN bus, and the attitude sensor
on the CAN bus or on its own serial port.

Every device is checked as it opens, within a stated time, so that a wrong or dead port is an error
at start-up, not a run that waits forever:
- LRF: each handshake command (QT, PP, BM) must be answered within ``ScipDriver.command_timeout_s``
  (0.5 s): "no SCIP reply" (silent) or "bytes but no SCIP reply" (another protocol).
- CAN on ``slcan`` with a device path as channel: the adapter must answer the probe within 1 s
  (estimator/drivers/slcan_probe.py); on any interface the bus must then carry frames (the motor
  drivers' statuses), watched for ``[can] silence_s``.
- AMU on serial: a valid text line within 1 s of the start command.
"""

from __future__ import annotations

import contextlib
from dataclasses import asdict, dataclass, is_dataclass
from typing import TYPE_CHECKING, Any

from estimator.onboard.config import OnboardConfig
from estimator.onboard.ports import Sample

if TYPE_CHECKING:
    from estimator.drivers.amu_serial import AmuSerialDriver
    from estimator.drivers.can_devices import CanDevices
    from estimator.drivers.can_reconnect import ReconnectingBus
    from estimator.drivers.scip_driver import ScipDriver


def device_stats(device: object) -> dict[str, Any]:
    """A driver's ``stats`` (a dataclass or a dict) as a dict, for the summary and the health packets."""
    stats = getattr(device, "stats", {})
    if is_dataclass(stats) and not isinstance(stats, type):
        return asdict(stats)
    return dict(stats) if isinstance(stats, dict) else {"value": str(stats)}


@dataclass
class OnboardDevices:
    """The opened devices: the LRF driver, the CAN bus, and the CAN devices (with the attitude source)."""

    lrf: ScipDriver
    bus: ReconnectingBus
    can: CanDevices | SerialAttitude

    def close(self) -> None:
        """Close everything (idempotent, never raises)."""
        for action in (self.lrf.close, getattr(self.can, "close_attitude", lambda: None), self.bus.shutdown):
            with contextlib.suppress(Exception):
                action()


class SerialAttitude:
    """CanDevices with the attitude read from the AMU's serial text output instead of its CAN frames."""

    def __init__(self, can: CanDevices, amu: AmuSerialDriver) -> None:
        self._can = can
        self.amu = amu

    def __getattr__(self, name: str) -> Any:
        return getattr(self._can, name)

    def command_tilt(self, target_deg: float, rate_deg_s: float) -> None:
        """The tilt motor, on the CAN bus."""
        self._can.command_tilt(target_deg, rate_deg_s)

    def command_wheels(self, speed_m_s: float) -> None:
        """The wheel motors, on the CAN bus."""
        self._can.command_wheels(speed_m_s)

    def start_amu(self) -> None:
        """The serial AMU was started when it opened (its first line was awaited)."""

    def stop_amu(self) -> None:
        """Stop the serial AMU's output."""
        self.amu.close()

    def close_attitude(self) -> None:
        """Close the AMU's port."""
        self.amu.close()

    def poll(self, timeout_s: float = 0.0) -> list[Sample]:
        """The CAN samples (motors), then the AMU's text samples stamped with the bus device time."""
        return [*self._can.poll(timeout_s=timeout_s), *self.amu.poll()]

    @property
    def stats(self) -> dict[str, Any]:
        """CAN and AMU-serial counters together."""
        return {**asdict(self._can.stats), "amu_serial": asdict(self.amu.stats)}


def open_devices(cfg: OnboardConfig) -> OnboardDevices:
    """Open and check every device of the config; PortError, DeviceTimeout or DeviceError naming it."""
    from estimator.drivers.scip_driver import ScipDriver

    lrf = ScipDriver(cfg.lrf.url, name="lrf", timeout_s=cfg.lrf.timeout_s)
    lrf.open()
    bus = None
    try:
        bus = _open_bus(cfg)
        can = _can_devices(cfg, bus)
    except BaseException:
        lrf.close()
        if bus is not None:
            bus.shutdown()
        raise
    return OnboardDevices(lrf, bus, can)


def _open_bus(cfg: OnboardConfig) -> ReconnectingBus:
    from estimator.drivers.can_devices import CanBusConfig
    from estimator.drivers.can_reconnect import ReconnectingBus
    from estimator.drivers.slcan_probe import probe_slcan
    from estimator.drivers.transport import buffered_channel

    c = cfg.can
    channel = c.channel
    if c.interface == "slcan" and "://" not in c.channel:  # a device path (a URL: replay, socket)
        probe_slcan(c.channel, name="can")
        channel = buffered_channel(c.channel)  # python-can reads byte by byte: buffer the port
    return ReconnectingBus(CanBusConfig(c.interface, channel, c.bitrate, dict(c.extra)))


def _can_devices(cfg: OnboardConfig, bus: ReconnectingBus) -> CanDevices | SerialAttitude:
    from estimator.drivers.amu_serial import AmuSerialDriver
    from estimator.drivers.can_devices import CanDevices

    can = CanDevices(bus, wheels=cfg.can.wheels, wheel_radius_m=cfg.estimator.wheel_radius_m)
    if cfg.attitude.interface != "serial":
        return can
    amu = AmuSerialDriver(cfg.attitude.url, can.clock, baudrate=cfg.attitude.baudrate)
    amu.open()
    return SerialAttitude(can, amu)
