"""The tilt-motor driver and the wheel drivers as CAN nodes, speaking the messages of ``motors.dbc``.

Each driver decodes its command with the motor codec (estimator.protocols.motors, the only codec) and
sends its status every ``period_s`` of device time, at exactly ``k * period_s`` (the driver's clock is the
simulated time; its first status is the first boundary at or after the first tick). The status carries
that time (DBC: "driver clock at the moment the angle was measured": the simulated time in ms, 24 bits)
and the value measured then: a backend with ``angle_deg_at(t_s)`` / ``encoder_counts_at(wheel, t_s)``
gives it at the status's own time, one without gives its value at the tick. A late tick sends every
status it passed, each at its own time (the bus orders them with the AMU's cycles,
firmware_sim/can/bus.py); a status that leaves a full period or more after its time is counted in
``frames_late``, never re-timed.

A command takes effect at the driver's control tick after the latest status it sent before the command
came (the status the onboard answered, when its reply is quicker than a period): ``effect_s``. A backend
with ``command_at(t_s, ...)`` / ``set_speed_at(wheel, t_s, ...)`` is given that time (the bench's motors
turn at it exactly, between physics steps, as direct mode's do: scenarios/runners/in_process.py); one
without is commanded at once. Before its first status a driver acts at once.

Order on the bus: DeviceSet attaches the motor drivers BEFORE the AMU, so a status and an AMU cycle of
the same device time go out status first. The onboard side stamps each AMU cycle with the latest motor
status time plus 20 ms per further cycle (estimator/drivers/can_devices.py).

Scheduled faults (firmware_sim/fault_plan.py): ``tilt.silent`` / ``wheels.silent`` (no status while the
fault lasts; ``wheel`` names one wheel, else all), ``tilt.stall`` (the tilt motor holds where it is: the
commands are kept and applied when the stall ends; its status keeps reporting the held angle, state
MOVING while a target is commanded, since motors.dbc has no stall bit), ``wheels.stall`` (the wheel's
encoder does not advance: the status repeats its count, state MOVING while a speed is commanded; the
count resumes from there when the stall ends).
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
from firmware_sim.can.bus import CanBus
from firmware_sim.fault_plan import FaultPlan, ScheduledFault

log = logging.getLogger(__name__)

PERIOD_S = 0.02
"""Status period of every motor driver (50 Hz, the AMU's rate)."""
WHEEL_RADIUS_M = 0.091
"""Wheel radius (docs/conventions.md: diameter 0.182 m); the driver turns rad/s into rim speed."""
DEVICE_TIME_MOD = 1 << 24
"""Device times are 24-bit millisecond counters (motors.dbc)."""
_AT_TARGET_DEG = 0.005
_EPS = 1e-9
_Command = TypeVar("_Command", TiltCommand, WheelCommand)
WHEEL_ALIASES = {"front_left": 0, "front_right": 1, "rear_left": 2, "rear_right": 3}
"""Long wheel names a fault may give, beside the short ones of WHEELS (FL, FR, RL, RR)."""


def device_time_ms(now_s: float) -> int:
    """The drivers' 24-bit millisecond clock at simulated time now_s."""
    return round(now_s * 1000.0) % DEVICE_TIME_MOD


def wheel_index(name: str) -> int | None:
    """The index of a wheel named as in WHEELS (FL...) or long (front_left...), any case; None if unknown."""
    key = name.strip()
    if key.upper() in WHEELS:
        return WHEELS.index(key.upper())
    return WHEEL_ALIASES.get(key.lower())


def _check_period(owner: str, period_s: float) -> None:
    if not (isinstance(period_s, int | float) and math.isfinite(period_s) and period_s > 0):
        raise ConfigError(f"{owner}.period_s={period_s!r}: must be a finite number > 0")


class _PeriodicNode:
    """A CAN node that sends one status at each multiple of ``period_s`` of device time (a ScheduledNode).

    Powered at its first tick: the first status is the first boundary at or after it. Each status is
    measured and stamped at its own boundary time, however late the tick that sends it.
    """

    target = ""
    """The fault plan's target of this driver (tilt, wheels)."""

    def __init__(self, bus: CanBus, period_s: float, fault_plan: FaultPlan | None = None) -> None:
        _check_period(type(self).__name__, period_s)
        self.bus = bus
        self.period_s = float(period_s)
        self.fault_plan = fault_plan if fault_plan is not None else bus.fault_plan
        self._next_k: int | None = None
        self.last_tick_s: float | None = None
        """Device time of the latest status boundary passed (its status sent, or silenced by a fault)."""
        self.statuses_sent = 0
        self.frames_late = 0
        """Statuses that left a full period or more after their own device time."""
        self.max_late_s = 0.0
        self.commands = 0
        self.bad_commands = 0
        self._ids: frozenset[int] | None = None

    def next_due_s(self) -> float | None:
        """Device time of the next status (None before the first tick)."""
        return None if self._next_k is None else self._next_k * self.period_s

    def tick(self, now_s: float) -> None:
        """Power on at the first tick; then follow the faults that act at now_s (a stall)."""
        if self._next_k is None:
            self._next_k = math.ceil(now_s / self.period_s - _EPS)
        self._follow_faults(now_s)

    def emit(self, t_s: float, now_s: float) -> None:
        """Send the status of boundary t_s (measured at t_s), unless a fault silences it."""
        self._next_k = round(t_s / self.period_s) + 1
        self.last_tick_s = t_s
        lateness = now_s - t_s
        self.max_late_s = max(self.max_late_s, lateness)
        if lateness >= self.period_s - _EPS:
            self.frames_late += 1
        silent = self._fault("silent", t_s)
        if silent is not None:
            self.fault_plan.count(silent, "frames_silenced")
            return
        self.statuses_sent += 1
        self.bus.send(encode_motor(self._status(t_s)), t_s, sender=self)

    def effect_s(self, now_s: float) -> float | None:
        """Device time a command that came at now_s acts: the control tick after the latest status sent
        (never before now_s); None before the first status (at once)."""
        if self.last_tick_s is None:
            return None
        return max(self.last_tick_s + self.period_s, now_s)

    def _fault(self, kind: str, t_s: float) -> ScheduledFault | None:
        """The fault of this driver's target and kind acting at t_s that applies to this driver."""
        if not self.fault_plan:
            return None
        for fault in reversed(self.fault_plan.active(self.target, (kind,), t_s)):
            if self._applies(fault):
                return fault
        return None

    def _applies(self, fault: ScheduledFault) -> bool:
        return True

    def _follow_faults(self, now_s: float) -> None:
        """Act on the motor as the faults at now_s say (the tilt's stall holds its backend)."""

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

    target = "tilt"

    def __init__(self, bus: CanBus, backend: TiltBackend, period_s: float = PERIOD_S,
                 fault_plan: FaultPlan | None = None) -> None:
        super().__init__(bus, period_s, fault_plan)
        self.backend = backend
        self.target_deg: float | None = None
        self.faults = TiltFault.NONE
        self._command: tuple[float, float] | None = None
        self._stall: ScheduledFault | None = None
        bus.attach(self)

    def _command_ids(self) -> tuple[int, ...]:
        return (encode_motor(TiltCommand(0.0)).arbitration_id,)

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """A tilt command moves the backend (kept for later while the motor is stalled)."""
        command = self._decode(frame, TiltCommand)
        if command is None:
            return
        self.commands += 1
        self.target_deg = command.target_deg
        self._command = (command.target_deg, command.rate_limit_dps)
        self._follow_faults(now_s)
        if self._stall is not None:
            self.fault_plan.count(self._stall, "commands_held")
            return
        at = getattr(self.backend, "command_at", None)
        if at is None:
            self.backend.command(command.target_deg, command.rate_limit_dps)
        else:
            at(self.effect_s(now_s), command.target_deg, command.rate_limit_dps)

    def _follow_faults(self, now_s: float) -> None:
        stall = self._fault("stall", now_s)
        if stall is not None and self._stall is None:  # the motor stops where it is
            self._stall = stall
            held = self.backend.angle_deg()
            self.backend.command(held, self._command[1] if self._command else 1.0)
        elif stall is None and self._stall is not None:  # free again: on to the commanded target
            self._stall = None
            if self._command is not None:
                self.backend.command(*self._command)

    def _angle_at(self, t_s: float) -> float:
        at = getattr(self.backend, "angle_deg_at", None)
        return float(at(t_s)) if at is not None else float(self.backend.angle_deg())

    def _status(self, t_s: float) -> TiltStatus:
        angle = self._angle_at(t_s)
        stall = self._fault("stall", t_s)
        if stall is not None:
            self.fault_plan.count(stall, "frames_stalled")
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

    target = "wheels"

    def __init__(self, bus: CanBus, backend: WheelBackend, wheel: int, period_s: float = PERIOD_S,
                 fault_plan: FaultPlan | None = None) -> None:
        if not isinstance(wheel, int) or not 0 <= wheel < len(WHEELS):
            raise ConfigError(f"WheelDriver.wheel={wheel!r}: allowed 0..{len(WHEELS) - 1} "
                              f"({', '.join(WHEELS)})")
        super().__init__(bus, period_s, fault_plan)
        self.backend = backend
        self.wheel = wheel
        self.speed_rad_s = 0.0
        self.faults = WheelFault.NONE
        self._stalled = False
        self._held_counts = 0
        self._lost_counts = 0
        """Counts the encoder did not see while stalled (the count resumes from where it stopped)."""
        self._unknown_wheels: set[int] = set()
        bus.attach(self)

    def _command_ids(self) -> tuple[int, ...]:
        return (encode_motor(WheelCommand(self.wheel, 0.0)).arbitration_id,)

    def _applies(self, fault: ScheduledFault) -> bool:
        name = fault.event.wheel
        if name is None:
            return True
        index = wheel_index(name)
        if index is None and fault.index not in self._unknown_wheels:
            self._unknown_wheels.add(fault.index)
            log.warning("fault %s: wheel %r is none of %s; it acts on no wheel", fault.event.name, name,
                        ", ".join(WHEELS))
        return index == self.wheel

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """A speed command for this wheel sets the backend's rim speed."""
        command = self._decode(frame, WheelCommand)
        if command is None or command.wheel != self.wheel:
            return
        self.commands += 1
        self.speed_rad_s = command.speed_rad_s
        at = getattr(self.backend, "set_speed_at", None)
        if at is None:
            self.backend.set_speed(self.wheel, command.speed_rad_s * WHEEL_RADIUS_M)
        else:
            at(self.wheel, self.effect_s(now_s), command.speed_rad_s * WHEEL_RADIUS_M)

    def _raw_counts(self, t_s: float | None = None) -> int:
        at = getattr(self.backend, "encoder_counts_at", None)
        if at is not None and t_s is not None:
            return int(at(self.wheel, t_s))
        return int(self.backend.encoder_counts(self.wheel))

    def _counts(self, t_s: float) -> int:
        """The encoder at t_s: held while a stall covers t_s, counting on from there once it ends."""
        stall = self._fault("stall", t_s)
        if stall is not None:
            if not self._stalled:
                self._stalled, self._held_counts = True, self._raw_counts(t_s) - self._lost_counts
            self.fault_plan.count(stall, "frames_stalled")
            return self._held_counts
        if self._stalled:
            self._stalled, self._lost_counts = False, self._raw_counts(t_s) - self._held_counts
        return self._raw_counts(t_s) - self._lost_counts

    def _status(self, t_s: float) -> WheelStatus:
        counts = self._counts(t_s)
        counts = (counts + (1 << 31)) % (1 << 32) - (1 << 31)  # an int32 counter wraps
        if self.faults:
            state = DriverState.FAULT
        else:
            state = DriverState.MOVING if self.speed_rad_s != 0.0 else DriverState.IDLE
        return WheelStatus(wheel=self.wheel, counts=counts, t_ms=device_time_ms(t_s), state=state,
                           faults=self.faults)


class MotorSet:
    """The motor drivers of a bus (each a ScheduledNode the bus sends in device-time order)."""

    def __init__(self, bus: CanBus) -> None:
        self.bus = bus
        self.drivers: list[_PeriodicNode] = []

    @property
    def frames_late(self) -> int:
        """Statuses of every driver that left a full period or more after their time."""
        return sum(driver.frames_late for driver in self.drivers)


def attach_motors(bus: CanBus, tilt: TiltBackend | None, wheels: WheelBackend | None,
                  period_s: float = PERIOD_S, fault_plan: FaultPlan | None = None) -> MotorSet:
    """Put the tilt driver (if ``tilt``) and the four wheel drivers (if ``wheels``) on the bus."""
    motors = MotorSet(bus)
    if tilt is not None:
        motors.drivers.append(TiltMotorDriver(bus, tilt, period_s, fault_plan))
    if wheels is not None:
        motors.drivers.extend(WheelDriver(bus, wheels, i, period_s, fault_plan) for i in range(len(WHEELS)))
    return motors
