"""The CAN devices of the rover (AMU attitude sensor, tilt motor driver, four wheel drivers) over python-can.

Device time: the AMU frames carry no time. The motor drivers' statuses carry a 24-bit ms device time
(motors.dbc), unwrapped here per driver. Each AMU cycle (one 0x041/0x042/0x043 triple) is stamped with
the BUS DEVICE TIME: the time of the latest motor status received, advanced by the AMU's 20 ms period
for each further AMU cycle that arrives before the next status. The emulated drivers send each status
at its own 20 ms device time, before the AMU frames of the same time (firmware_sim/can/bus.py), so the
first cycle after a status takes that status's time. Before any motor status has been seen, AMU cycles
are counted from 0 s (``stats.amu_before_bus_time``); after the bus is reopened, the AMU cycles before the
next motor status are dropped (``stats.amu_after_reopen``): the time before the gap would stamp them.
python-can's ``msg.timestamp`` (host wall clock) is never used. Incomplete triples, bad lengths and
unknown IDs are counted and dropped.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Protocol

import can

from estimator.constants import WHEEL_NAMES, WHEEL_RADIUS_M
from estimator.drivers.can_assembly import AmuAssembler, BusClock, CanDevicesStats, WheelAssembler
from estimator.errors import ConfigError, PortError, ProtocolError
from estimator.protocols.amu import (
    ID_ACCEL,
    ID_ANGLES,
    ID_COMMAND,
    ID_RATES,
    AmuCommand,
    decode_amu,
    encode_amu,
)
from estimator.protocols.motors import (
    TiltCommand,
    TiltStatus,
    WheelCommand,
    WheelStatus,
    database,
    decode_motor,
    encode_motor,
)
from estimator.protocols.samples import AttitudeSample, TiltSample, WheelSample
from estimator.protocols.slcan import CanFrame
from estimator.validation import (
    REQUIRED,
    BadValueError,
    Validated,
    check_number,
    checked,
    choice,
    custom,
    integer,
    show,
    text,
)

log = logging.getLogger(__name__)

AMU_PERIOD_S = 0.02
MAX_FRAMES_PER_POLL = 10000
_AMU_IDS = (ID_ANGLES, ID_RATES, ID_ACCEL)

Sample = AttitudeSample | TiltSample | WheelSample


def _bus_kwargs(value: Any) -> Mapping[str, object]:
    """The interface's own keyword arguments, held read-only."""
    if not isinstance(value, Mapping):
        raise BadValueError(f"{show(value)} is not allowed; allowed: a table of keyword arguments")
    return MappingProxyType(dict(value))


@dataclass(frozen=True)
class CanBusConfig(Validated):
    """A python-can bus: interface (slcan, socketcan, virtual, ...), channel, bit rate, extra kwargs."""

    interface: str = choice(REQUIRED, tuple(sorted(can.interfaces.VALID_INTERFACES)))
    channel: str = text(REQUIRED, nonempty=True)
    bitrate: int = integer(1_000_000, 10_000, 1_000_000)
    extra: Mapping[str, object] = custom({}, _bus_kwargs, schema={"type": "object"})
    name: str = text("can", doc="the bus's name in messages")


def open_can_bus(cfg: CanBusConfig) -> can.BusABC:
    """The open python-can bus of ``cfg``; PortError naming the device, interface and channel."""
    try:
        extra: dict[str, Any] = dict(cfg.extra)  # the interface's own keyword arguments
        return can.Bus(interface=cfg.interface, channel=cfg.channel, bitrate=cfg.bitrate, **extra)
    except (can.CanError, OSError, ValueError, TypeError) as exc:
        raise PortError(f"{cfg.name}: cannot open CAN bus {cfg.interface}:{cfg.channel}: {exc}") from exc


def _indices(wheels: tuple[str, ...]) -> tuple[int, ...]:
    """Indices of distinct wheel names out of WHEEL_NAMES."""
    if any(name not in WHEEL_NAMES for name in wheels) or len(set(wheels)) != len(wheels):
        raise BadValueError(f"{show(wheels)} is not allowed; allowed: distinct names out of "
                            f"{', '.join(WHEEL_NAMES)}")
    return tuple(WHEEL_NAMES.index(name) for name in wheels)


def wheel_indices(wheels: tuple[str, ...]) -> tuple[int, ...]:
    """Indices of wheel names; ConfigError listing the valid names."""
    indices: tuple[int, ...] = checked("CanDevices", "wheels", wheels, _indices)
    return indices


class MessageBus(Protocol):
    """What CanDevices uses of a bus: a python-can bus, or the ReconnectingBus that reopens one."""

    def send(self, msg: can.Message) -> None:
        """Send one message."""
        ...

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next message, or None after ``timeout`` seconds."""
        ...


class CanDevices:
    """Commands to the AMU and motor drivers, and their samples in project conventions and device time."""

    def __init__(self, bus: MessageBus, *, wheels: tuple[str, ...] = WHEEL_NAMES,
                 wheel_radius_m: float = WHEEL_RADIUS_M) -> None:
        self.wheel_radius_m: float = checked("CanDevices", "wheel_radius_m", wheel_radius_m,
                                             lambda v: check_number(v, 0.0, None, lo_open=True))
        self.bus = bus
        self.wheels = wheel_indices(tuple(wheels))
        self.stats = CanDevicesStats()
        self.clock = BusClock()
        self._amu = AmuAssembler(self.clock, self.stats, AMU_PERIOD_S)
        self._wheels = WheelAssembler(self.wheels, self.stats)
        self._motor_ids = frozenset(m.frame_id for m in database().messages)
        self.last_tilt_status: TiltStatus | None = None
        self.last_wheel_status: dict[int, WheelStatus] = {}
        self._amu_on = False
        self._generation = getattr(bus, "generation", 0)

    # commands
    def _send(self, frame: CanFrame) -> None:
        self.bus.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data,
                                  is_extended_id=frame.is_extended))

    def start_amu(self) -> None:
        """Start the AMU's output (0x050 01 01); sent again after the bus is reopened."""
        self._amu_on = True
        self._send(encode_amu(AmuCommand(start=True)))

    def stop_amu(self) -> None:
        """Stop the AMU's output (0x050 00 00)."""
        self._amu_on = False
        self._send(encode_amu(AmuCommand(start=False)))

    def command_tilt(self, target_deg: float, rate_deg_s: float) -> None:
        """Move the LRF tilt to ``target_deg`` (from the downward vertical) at ``rate_deg_s``."""
        self._send(encode_motor(TiltCommand(target_deg=target_deg, rate_limit_dps=rate_deg_s)))

    def command_wheels(self, speed_m_s: float) -> None:
        """Drive every present wheel at rim speed ``speed_m_s`` (rotation rate = speed / radius)."""
        if not math.isfinite(speed_m_s):
            raise ConfigError(f"speed_m_s={speed_m_s!r}: must be finite")
        rate = round(speed_m_s / self.wheel_radius_m, 3)
        for wheel in self.wheels:
            self._send(encode_motor(WheelCommand(wheel=wheel, speed_rad_s=rate)))

    # samples
    def poll(self, timeout_s: float = 0.0) -> list[Sample]:
        """Samples of every frame received (waiting up to ``timeout_s`` for the first one)."""
        out: list[Sample] = []
        msg = self.bus.recv(timeout=timeout_s)
        generation = getattr(self.bus, "generation", 0)
        if generation != self._generation:  # the adapter came back: a fresh AMU waits for its start
            self._generation = generation
            self._amu.hold()  # its cycles before the next status would take the time before the gap
            if self._amu_on:
                self.start_amu()
        for i in range(MAX_FRAMES_PER_POLL):
            if msg is not None:
                self._handle(msg, out)
            elif not self._bytes_waiting():
                break
            if i + 1 == MAX_FRAMES_PER_POLL:
                break  # the poll's bound: what waits is the next poll's; nothing received is left unhandled
            msg = self.bus.recv(timeout=0.0)
        return out

    def _bytes_waiting(self) -> bool:
        """True when the bus's port holds unread bytes: python-can's recv(timeout=0) returns None for a line
        that is no frame (a ``z`` acknowledgement, an ``F`` status reply), not only when nothing waits."""
        port = getattr(self.bus, "port", None)
        try:
            return int(getattr(port, "in_waiting", 0) or 0) > 0
        except (OSError, ValueError, TypeError):  # a port that went away: the bus reopens it
            return False

    def _handle(self, msg: can.Message, out: list[Sample]) -> None:
        self.stats.frames += 1
        ident = msg.arbitration_id
        if msg.is_error_frame or msg.is_fd or (ident not in _AMU_IDS and ident not in self._motor_ids
                                                and ident != ID_COMMAND) or msg.is_extended_id:
            self.stats.unknown_ids += 1
            return
        if ident == ID_COMMAND:
            return  # another host's AMU command
        try:
            frame = CanFrame(ident, bytes(msg.data), is_remote=msg.is_remote_frame,
                             dlc=msg.dlc if msg.is_remote_frame else None)
            if ident in _AMU_IDS:
                self._amu_frame(frame, out)
            else:
                self._motor_frame(frame, out)
        except (ProtocolError, ConfigError) as exc:
            self.stats.bad_frames += 1
            log.warning("CAN frame 0x%03X dropped: %s", ident, exc)

    def _amu_frame(self, frame: CanFrame, out: list[Sample]) -> None:
        message = decode_amu(frame)
        if isinstance(message, AmuCommand):  # not reached: only the three data IDs come here
            return
        sample = self._amu.add(message)
        if sample is not None:
            self.stats.attitude_samples += 1
            out.append(sample)

    def _motor_frame(self, frame: CanFrame, out: list[Sample]) -> None:
        message = decode_motor(frame)
        if isinstance(message, TiltStatus):
            t_s = self.clock.status_time_s(frame.arbitration_id, message.t_ms)
            self.last_tilt_status = message
            self.stats.tilt_samples += 1
            out.append(message.sample(t_s))
        elif isinstance(message, WheelStatus):
            t_s = self.clock.status_time_s(frame.arbitration_id, message.t_ms)
            self.last_wheel_status[message.wheel] = message
            samples = self._wheels.add(message.wheel, message.counts, t_s)
            self.stats.wheel_samples += len(samples)
            out.extend(samples)
