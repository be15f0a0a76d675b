"""The tilt-motor driver and the wheel drivers as CAN nodes, speaking the messages of ``motors.dbc``.

Each driver decodes its command with the motor codec (estimator.protocols.motors, the only codec) and
sends its status once per ``period_s`` of simulated time (at the first tick past each ``k * period_s``);
the status carries the driver's device time when it was measured: the simulated time in ms, 24 bits.

Order on the bus: DeviceSet attaches the MotorSet BEFORE the AMU and makes the AMU its follower; the
MotorSet, ticked first, ticks the AMU up to just before the tick time, sends the statuses (measured and
stamped at the tick time), then ticks the AMU on to now: a status of time t goes out after the AMU
frames before t and before those of t and later, even when a tick comes late. The
onboard side stamps each AMU cycle with the latest motor status time plus 20 ms per further cycle
(estimator/drivers/can_devices.py); this order bounds that stamp's error by one period plus the
tick latency.
"""

from __future__ import annotations

import logging
import math
from typing import TypeVar

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols.motors import (
    WHEELS,
    DriverState,
    MotorMessage,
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
from firmware_sim.can.bus import CanBus, CanNode

log = logging.getLogger(__name__)

PERIOD_S = 0.02
"""Status period of every motor driver (50 Hz, the AMU's rate)."""
WHEEL_RADIUS_M = 0.091
"""Wheel radius (docs/conventions.md: diameter 0.182 m); the driver turns rad/s into rim speed."""
DEVICE_TIME_MOD = 1 << 24
"""Device times are 24-bit millisecond counters (motors.dbc)."""
_AT_TARGET_DEG = 0.005
_BEFORE_S = 1e-6
_Command = TypeVar("_Command", TiltCommand, WheelCommand)


def device_time_ms(now_s: float) -> int:
    """The drivers' 24-bit millisecond clock at simulated time now_s."""
    return round(now_s * 1000.0) % DEVICE_TIME_MOD


def _check_period(owner: str, period_s: float) -> None:
    if not (isinstance(period_s, int | float) and math.isfinite(period_s) and period_s > 0):
        raise ConfigError(f"{owner}.period_s={period_s!r}: must be a finite number > 0")


class _PeriodicNode:
    """A CAN node that sends one status at the first tick past each multiple of ``period_s``.

    The status is measured at the tick and carries the tick's time (DBC: "driver clock at the moment
    the angle was measured"); a late tick sends one status, never a backlog (the backends hold no
    history, so a missed status could only repeat today's value under an old time).
    """

    def __init__(self, bus: CanBus, period_s: float) -> None:
        _check_period(type(self).__name__, period_s)
        self.bus = bus
        self.period_s = float(period_s)
        self._next_k: int | None = None
        self.statuses_sent = 0
        self.commands = 0
        self.bad_commands = 0
        self._ids: frozenset[int] | None = None

    def due(self, now_s: float) -> float | None:
        """Time of the status a tick at now_s sends, or None when none is due."""
        k = math.floor(now_s / self.period_s + 1e-9)
        if self._next_k is not None and k < self._next_k:
            return None
        return k * self.period_s

    def tick(self, now_s: float) -> None:
        """When a period boundary was crossed, measure now and send the status stamped now_s."""
        boundary_s = self.due(now_s)
        if boundary_s is None:
            return
        self._next_k = round(boundary_s / self.period_s) + 1
        self.statuses_sent += 1
        self.bus.send(encode_motor(self._status(now_s)), now_s, sender=self)

    def _decode(self, frame: CanFrame, kind: type[_Command]) -> _Command | None:
        """The frame's message when it is of ``kind``; bad frames of our IDs are counted and logged.

        Frames of other IDs (the statuses of the other drivers, the AMU) are passed over undecoded.
        """
        if self._ids is None:
            self._ids = frozenset(self._command_ids())
        if frame.arbitration_id not in self._ids:
            return None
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

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """A frame another node sent (each driver takes its own command)."""
        raise NotImplementedError

    def _status(self, t_s: float) -> MotorMessage:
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


class MotorSet:
    """The motor drivers of a bus and their scheduler: within one bus tick, statuses and the frames of the
    ``followers`` (the AMU) go out in time order, each status before the follower frames of its time."""

    def __init__(self, bus: CanBus) -> None:
        self.bus = bus
        self.drivers: list[_PeriodicNode] = []
        self.followers: list[CanNode] = []
        bus.attach(self)  # before the drivers and the AMU: ticked first

    def follow(self, node: CanNode) -> None:
        """Tick ``node`` (a CanNode with an idempotent ``tick``) interleaved with the statuses."""
        self.followers.append(node)

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """The drivers hear their commands themselves."""

    def tick(self, now_s: float) -> None:
        """Follower frames due before now_s, then the statuses due (stamped now_s), then the rest."""
        if any(d.due(now_s) is not None for d in self.drivers):
            for node in self.followers:
                node.tick(now_s - _BEFORE_S)
            for driver in self.drivers:
                driver.tick(now_s)
        for node in self.followers:
            node.tick(now_s)


def attach_motors(bus: CanBus, tilt: TiltBackend | None, wheels: WheelBackend | None,
                  period_s: float = PERIOD_S) -> MotorSet:
    """Put the tilt driver (if ``tilt``) and the four wheel drivers (if ``wheels``) on the bus."""
    motors = MotorSet(bus)
    if tilt is not None:
        motors.drivers.append(TiltMotorDriver(bus, tilt, period_s))
    if wheels is not None:
        motors.drivers.extend(WheelDriver(bus, wheels, i, period_s) for i in range(len(WHEELS)))
    return motors
