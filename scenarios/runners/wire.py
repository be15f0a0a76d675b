"""Direct mode's samples and commands as they cross the CAN wire in HIL mode.

In HIL mode the attitude and the tilt reach the onboard through their devices' codecs: the AMU's
frames carry 1/128 deg per count (estimator/protocols/amu.py), the tilt driver's status 0.01 deg
(motors.dbc), and every sample is stamped with a driver's whole-millisecond device time. The commands
go the other way: a tilt target and rate in 0.01 deg (/s), a wheel speed in 0.001 rad/s. Direct mode
hands both over in-process; passed through the same codecs here, the onboard and the world see the same
values in both modes (issue 22: one seed, one verdict). Wheel samples already carry encoder counts; they
and the scan lines (the SCIP timestamp) take the whole-millisecond device time too.
"""

from __future__ import annotations

import dataclasses
import functools
import math

from estimator.constants import WHEEL_RADIUS_M as ONBOARD_WHEEL_RADIUS_M
from estimator.protocols.amu import AmuAngles, AmuRates, attitude_sample, decode_amu
from estimator.protocols.motors import TiltCommand, TiltStatus, WheelCommand, decode_motor, encode_motor
from estimator.protocols.samples import AttitudeSample, ScanLine, TiltSample, WheelSample
from firmware_sim.can.amu import amu_attitude_frames
from firmware_sim.can.motors import WHEEL_RADIUS_M


def device_time_s(t_s: float) -> float:
    """The time a driver's whole-millisecond device clock gives for simulated time ``t_s``."""
    return round(t_s * 1000.0) / 1000.0


def wire_attitude(sample: AttitudeSample) -> AttitudeSample:
    """The attitude as the AMU's angle and rate frames carry it (amu_attitude_frames, without the
    acceleration frame the sample does not carry), stamped at the bus's device time."""
    angles, rates = (decode_amu(frame) for frame in amu_attitude_frames(sample))
    assert isinstance(angles, AmuAngles) and isinstance(rates, AmuRates)
    return attitude_sample(angles, device_time_s(sample.t_s), rates)


def wire_tilt(sample: TiltSample) -> TiltSample:
    """The tilt as the tilt driver's status carries it (as firmware_sim/can/motors.py sends it)."""
    angle_deg = _status_angle_deg(round(math.degrees(sample.tilt_rad), 2))
    return TiltSample(t_s=device_time_s(sample.t_s), tilt_rad=math.radians(angle_deg))


@functools.lru_cache(maxsize=4096)
def _status_angle_deg(angle_deg: float) -> float:
    """The angle a tilt status decodes to (a nod repeats its angles: each is encoded once)."""
    decoded = decode_motor(encode_motor(TiltStatus(angle_deg=angle_deg, t_ms=0)))
    assert isinstance(decoded, TiltStatus)
    return decoded.angle_deg


def wire_sample(sample: object) -> object:
    """Any world sample as the onboard receives it in HIL mode (other kinds unchanged)."""
    if isinstance(sample, AttitudeSample):
        return wire_attitude(sample)
    if isinstance(sample, TiltSample):
        return wire_tilt(sample)
    if isinstance(sample, WheelSample | ScanLine):
        return dataclasses.replace(sample, t_s=device_time_s(sample.t_s))
    return sample


def wire_tilt_command(target_deg: float, rate_deg_s: float) -> tuple[float, float]:
    """A tilt target and rate limit as the tilt driver decodes the onboard's command."""
    decoded = decode_motor(encode_motor(TiltCommand(target_deg=target_deg, rate_limit_dps=rate_deg_s)))
    assert isinstance(decoded, TiltCommand)
    return decoded.target_deg, decoded.rate_limit_dps


def wire_wheel_speed_m_s(speed_m_s: float) -> float:
    """A rim speed as a wheel driver applies the onboard's command (its rate rounded as the onboard's CAN
    driver rounds it, estimator/drivers/can_devices.py, then the frame's 0.001 rad/s)."""
    rate = round(speed_m_s / ONBOARD_WHEEL_RADIUS_M, 3)
    decoded = decode_motor(encode_motor(WheelCommand(wheel=0, speed_rad_s=rate)))
    assert isinstance(decoded, WheelCommand)
    return decoded.speed_rad_s * WHEEL_RADIUS_M
