"""The tilt-motor driver and the wheel drivers as CAN nodes, speaking the messages of ``motors.dbc``.

Each driver decodes its command with the motor codec (estimator.protocols.motors, the only codec) and
sends its status every ``period_s`` of simulated time, on the grid ``k * period_s``; the status carries
the driver's device time: the simulated time in ms, wrapped to 24 bits.

Order on the bus: DeviceSet attaches the motor drivers BEFORE the AMU, and ``CanBus.tick`` ticks the
nodes in attach order, so within one simulated tick the motor statuses go out before the AMU frames.
The onboard side stamps each AMU cycle with the latest motor status time (see
estimator/drivers/can_devices.py), which this order keeps consistent.
"""

from __future__ import annotations

import logging
import math

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols.motors import (
    WHEELS,
    DriverState,
    TiltCommand,
    TiltFault,
    TiltStatus,
    WheelCommand,
    WheelFault,
    WheelStatus,
    decode_motor,
    encode_motor,
)
from estimator.protocols.slcan import CanFrame
from firmware_sim.backends import TiltBackend, WheelBackend
from firmware_sim.can_bus import CanBus

log = logging.getLogger(__name__)

PERIOD_S = 0.02
"""Status period of every motor driver (50 Hz, the AMU's rate)."""
WHEEL_RADIUS_M = 0.091
"""Wheel radius (docs/conventions.md: diameter 0.182 m); the driver turns rad/s into rim speed."""
DEVICE_TIME_MOD = 1 << 24
"""Device times are 24-bit millisecond counters (motors.dbc)."""
_AT_TARGET_DEG = 0.005


def device_time_ms(now_s: float) -> int:
    """The drivers' 24-bit millisecond clock at simulated time now_s."""
    return round(now_s * 1000.0) % DEVICE_TIME_MOD


def _check_period(owner: str, period_s: float) -> None:
    if not (isinstance(period_s, int | float) and math.isfinite(period_s) and period_s > 0):
        raise ConfigError(f"{owner}.period_s={period_s!r}: must be a finite number > 0")


class _PeriodicNode:
    """A CAN node that sends one status on every multiple of ``period_s`` reached by a tick."""

    def __init__(self, bus: CanBus, period_s: float) -> None:
        _check_period(type(self).__name__, period_s)
        self.bus = bus
        self.period_s = float(period_s)
        self._next_k: int | None = None
        self.statuses_sent = 0
        self.commands = 0
        self.bad_commands = 0

    def tick(self, now_s: float) -> None:
        """Send the status of the latest period boundary reached since the last tick (at most one)."""
        k = math.floor(now_s / self.period_s + 1e-9)
        if self._next_k is not None and k < self._next_k:
            return
        self._next_k = k + 1
        t_s = k * self.period_s
        self.statuses_sent += 1
        self.bus.send(encode_motor(self._status(t_s)), t_s, sender=self)

    def _decode(self, frame: CanFrame, kind: type) -> object | None:
        """The frame's message when it is of ``kind``; bad frames of our IDs are counted and logged."""
        try:
            message = decode_motor(frame)
        except ProtocolError as exc:
            if frame.arbitration_id in self._command_ids():
                self.bad_commands += 1
                log.warning("%s: bad command frame: %s", type(self).__name__, exc)
            return None
        return message if isinstance(message, kind) else None

    def _command_ids(self) -> tuple[int, ...]:
        return ()

    def _status(self, t_s: float) -> object:
        raise NotImplementedError


class TiltMotorDriver(_PeriodicNode):
    """The LRF tilt motor driver: TiltCommand -> backend.command; TiltStatus every period."""

    def __init__(self, bus: CanBus, backend: TiltBackend, period_s: float = PERIOD_S) -> None:
        super().__init__(bus, period_s)
        self.backend = backend
        self.target_deg: float | None = None
        self.faults = TiltFault.NONE
        bus.attach(self)

    def _command_ids(self) -> tuple[int, ...]:
        return (encode_motor(TiltCommand(0.0)).arbitration_id,)

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """A tilt command moves the backend; everything else is ignored."""
        command = self._decode(frame, TiltCommand)
        if command is None:
            return
        self.commands += 1
        self.target_deg = command.target_deg
        self.backend.command(command.target_deg, command.rate_limit_dps)

    def _status(self, t_s: float) -> TiltStatus:
        angle = self.backend.angle_deg()
        return TiltStatus(angle_deg=round(angle, 2), t_ms=device_time_ms(t_s), state=self._state(angle),
                          faults=self.faults)

    def _state(self, angle_deg: float) -> DriverState:
        if self.faults:
            return DriverState.FAULT
        if self.target_deg is None:
            return DriverState.IDLE
        at_target = abs(angle_deg - self.target_deg) <= _AT_TARGET_DEG
        return DriverState.HOLDING if at_target else DriverState.MOVING


class WheelDriver(_PeriodicNode):
    """One wheel driver: WheelCommand (rad/s) -> backend.set_speed (m/s); WheelStatus every period."""

    def __init__(self, bus: CanBus, backend: WheelBackend, wheel: int, period_s: float = PERIOD_S) -> None:
        if not isinstance(wheel, int) or not 0 <= wheel < len(WHEELS):
            raise ConfigError(f"WheelDriver.wheel={wheel!r}: allowed 0..{len(WHEELS) - 1} "
                              f"({', '.join(WHEELS)})")
        super().__init__(bus, period_s)
        self.backend = backend
        self.wheel = wheel
        self.speed_rad_s = 0.0
        self.faults = WheelFault.NONE
        bus.attach(self)

    def _command_ids(self) -> tuple[int, ...]:
        return (encode_motor(WheelCommand(self.wheel, 0.0)).arbitration_id,)

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """A speed command for this wheel sets the backend's rim speed."""
        command = self._decode(frame, WheelCommand)
        if command is None or command.wheel != self.wheel:
            return
        self.commands += 1
        self.speed_rad_s = command.speed_rad_s
        self.backend.set_speed(self.wheel, command.speed_rad_s * WHEEL_RADIUS_M)

    def _status(self, t_s: float) -> WheelStatus:
        counts = int(self.backend.encoder_counts(self.wheel))
        counts = (counts + (1 << 31)) % (1 << 32) - (1 << 31)  # an int32 counter wraps
        if self.faults:
            state = DriverState.FAULT
        else:
            state = DriverState.MOVING if self.speed_rad_s != 0.0 else DriverState.IDLE
        return WheelStatus(wheel=self.wheel, counts=counts, t_ms=device_time_ms(t_s), state=state,
                           faults=self.faults)


def attach_motors(bus: CanBus, tilt: TiltBackend | None, wheels: WheelBackend | None,
                  period_s: float = PERIOD_S) -> list[_PeriodicNode]:
    """Put the tilt driver (if ``tilt``) and the four wheel drivers (if ``wheels``) on the bus."""
    nodes: list[_PeriodicNode] = []
    if tilt is not None:
        nodes.append(TiltMotorDriver(bus, tilt, period_s))
    if wheels is not None:
        nodes.extend(WheelDriver(bus, wheels, i, period_s) for i in range(len(WHEELS)))
    return nodes
