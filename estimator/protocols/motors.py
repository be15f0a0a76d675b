"""Motor CAN messages (tilt driver, four wheel drivers, bus sync) defined in ``motors.dbc``, via cantools."""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from importlib import resources

import cantools

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols.samples import TiltSample
from estimator.protocols.slcan import CanFrame

WHEELS = ("FL", "FR", "RL", "RR")
"""Wheel order of the project: front-left, front-right, rear-left, rear-right."""


class DriverState(enum.IntEnum):
    """The ``State`` signal of every driver status (VAL_ table of the DBC)."""

    IDLE = 0
    MOVING = 1
    HOLDING = 2
    HOMING = 3
    FAULT = 4


class TiltFault(enum.IntFlag):
    """Fault bits of TiltStatus."""

    NONE = 0
    OVERCURRENT = 1
    OVERTEMPERATURE = 2
    ENCODER = 4
    LIMIT_SWITCH = 8
    COMMAND_TIMEOUT = 16
    UNDERVOLTAGE = 32


class WheelFault(enum.IntFlag):
    """Fault bits of WheelStatus."""

    NONE = 0
    OVERCURRENT = 1
    OVERTEMPERATURE = 2
    ENCODER = 4
    COMMAND_TIMEOUT = 8


@cache
def database() -> cantools.database.can.Database:
    """The motors DBC (package data of ``estimator.protocols``), parsed once."""
    text = resources.files("estimator.protocols").joinpath("motors.dbc").read_text(encoding="ascii")
    db = cantools.database.load_string(text, database_format="dbc")
    if not isinstance(db, cantools.database.can.Database):
        raise ConfigError(f"motors.dbc loads as {type(db).__name__}, not a CAN database")
    return db


@dataclass(frozen=True)
class BusSync:
    """Controller time broadcast."""

    t_ms: int
    counter: int = 0


@dataclass(frozen=True)
class TiltCommand:
    """Tilt target (deg from the downward vertical) and rate limit (deg/s)."""

    target_deg: float
    rate_limit_dps: float = 7.0


@dataclass(frozen=True)
class TiltStatus:
    """Measured tilt angle (deg), driver time (ms, 24-bit), state and fault bits."""

    angle_deg: float
    t_ms: int
    state: DriverState = DriverState.IDLE
    faults: TiltFault = TiltFault.NONE

    def sample(self, t_s: float) -> TiltSample:
        """The project's TiltSample stamped ``t_s`` (the caller converts the device time)."""
        return TiltSample(t_s=t_s, tilt_rad=math.radians(self.angle_deg))


@dataclass(frozen=True)
class WheelCommand:
    """Target wheel rotation speed (rad/s) of wheel ``wheel`` (index into WHEELS)."""

    wheel: int
    speed_rad_s: float


@dataclass(frozen=True)
class WheelStatus:
    """Encoder counts (int32), driver time (ms, 24-bit), state and fault bits of one wheel."""

    wheel: int
    counts: int
    t_ms: int
    state: DriverState = DriverState.IDLE
    faults: WheelFault = WheelFault.NONE


MotorMessage = BusSync | TiltCommand | TiltStatus | WheelCommand | WheelStatus
_SIGNALS: dict[type[MotorMessage], dict[str, str]] = {
    BusSync: {"t_ms": "BusTime", "counter": "Counter"},
    TiltCommand: {"target_deg": "TargetAngle", "rate_limit_dps": "RateLimit"},
    TiltStatus: {"angle_deg": "MeasuredAngle", "t_ms": "DeviceTime", "state": "State", "faults": "Faults"},
    WheelCommand: {"speed_rad_s": "TargetSpeed"},
    WheelStatus: {"counts": "EncoderCounts", "t_ms": "DeviceTime", "state": "State", "faults": "Faults"},
}
"""Dataclass field -> DBC signal of each message."""
_CASTS = {"state": DriverState, "t_ms": int, "counter": int, "counts": int}


def message_name(message: MotorMessage) -> str:
    """DBC message name of a message (wheel messages carry the wheel suffix)."""
    base = type(message).__name__
    if isinstance(message, WheelCommand | WheelStatus):
        if not 0 <= message.wheel < len(WHEELS):
            raise ConfigError(f"wheel={message.wheel}: allowed 0..{len(WHEELS) - 1} ({', '.join(WHEELS)})")
        return f"{base}_{WHEELS[message.wheel]}"
    return base


def encode_motor(message: MotorMessage) -> CanFrame:
    """CAN frame of a message; a value outside its DBC signal range raises ConfigError naming the signal."""
    dbc = database().get_message_by_name(message_name(message))
    values: dict[str, float] = {}
    for field_name, signal_name in _SIGNALS[type(message)].items():
        value = getattr(message, field_name)
        signal = dbc.get_signal_by_name(signal_name)
        _check_range(dbc.name, signal, value, ConfigError)
        values[signal_name] = int(value) if isinstance(value, enum.IntEnum | enum.IntFlag) else value
    return CanFrame(dbc.frame_id, dbc.encode(values, strict=False))


def decode_motor(frame: CanFrame) -> MotorMessage:
    """Message of a motor frame; ProtocolError for an unknown ID, a wrong length or an out-of-range signal."""
    try:
        dbc = database().get_message_by_frame_id(frame.arbitration_id)
    except KeyError:
        raise ProtocolError(f"0x{frame.arbitration_id:03X} is no motor message", raw=frame.data) from None
    if frame.is_remote or frame.is_extended or len(frame.data) != dbc.length:
        raise ProtocolError(f"{dbc.name} needs a standard data frame of {dbc.length} bytes, got {frame}",
                            raw=frame.data)
    raw = dbc.decode(frame.data, decode_choices=False, scaling=True)
    if not isinstance(raw, dict):  # a container message; motors.dbc has none
        raise ProtocolError(f"{dbc.name} decodes as a container", raw=frame.data)
    base, _, wheel = dbc.name.partition("_")
    cls = {c.__name__: c for c in _SIGNALS}[base]
    kwargs: dict[str, object] = {"wheel": WHEELS.index(wheel)} if wheel else {}
    for field_name, signal_name in _SIGNALS[cls].items():
        value = raw[signal_name]
        if not isinstance(value, int | float):  # choices are not decoded
            raise ProtocolError(f"{dbc.name}.{signal_name}={value!r} is not a number", raw=frame.data)
        _check_range(dbc.name, dbc.get_signal_by_name(signal_name), value, ProtocolError, frame.data)
        kwargs[field_name] = _cast(cls, field_name, value)
    make: Callable[..., MotorMessage] = cls
    return make(**kwargs)


def _cast(cls: type[MotorMessage], field_name: str, value: float) -> object:
    if field_name == "faults":
        return (TiltFault if cls is TiltStatus else WheelFault)(int(value))
    cast = _CASTS.get(field_name)
    return cast(int(value)) if cast else round(float(value), 9)  # no float noise from the scaling


def _check_range(message: str, signal: cantools.database.can.Signal, value: float,
                 error: type[ConfigError | ProtocolError], raw: bytes = b"") -> None:
    lo, hi = signal.minimum, signal.maximum
    number = float(value)
    if not math.isfinite(number) or (lo is not None and number < lo) or (hi is not None and number > hi):
        text = f"{message}.{signal.name}={value!r}: allowed {lo}..{hi} {signal.unit or ''}".rstrip()
        raise error(text, raw) if error is ProtocolError else error(text)
