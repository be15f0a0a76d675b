"""Motor CAN messages from motors.dbc: golden frames worked out by hand from the DBC, round trips, ranges."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols import motors
from estimator.protocols.motors import (
    BusSync,
    DriverState,
    TiltCommand,
    TiltFault,
    TiltStatus,
    WheelCommand,
    WheelFault,
    WheelStatus,
)
from estimator.protocols.slcan import CanFrame


def test_golden_tilt_command():
    # TiltCommand 0x100, 4 bytes, little-endian: TargetAngle 0|16@1- scale 0.01 -> 45.00 deg = 4500 = 0x1194
    # -> bytes 94 11; RateLimit 16|16@1+ scale 0.01 -> 7.00 deg/s = 700 = 0x02BC -> bytes BC 02.
    frame = motors.encode_motor(TiltCommand(45.0, 7.0))
    assert frame == CanFrame(0x100, bytes.fromhex("9411BC02"))
    assert motors.decode_motor(frame) == TiltCommand(45.0, 7.0)


def test_golden_wheel_status():
    # WheelStatus_FR 0x121, 8 bytes: EncoderCounts 0|32@1- = -2 -> FE FF FF FF; DeviceTime 32|24@1+ = 0x123456
    # -> 56 34 12; State 56|4 = 1 (Moving) in the low nibble of byte 7, Faults 60|4 = 2 (overtemp) in the high
    # nibble -> 0x21.
    status = WheelStatus(1, -2, 0x123456, DriverState.MOVING, WheelFault.OVERTEMPERATURE)
    frame = motors.encode_motor(status)
    assert frame == CanFrame(0x121, bytes.fromhex("FEFFFFFF56341221"))
    assert motors.decode_motor(frame) == status


def test_ids_do_not_collide_with_the_amu_and_are_unique():
    ids = [m.frame_id for m in motors.database().messages]
    assert len(ids) == len(set(ids)) == 11
    assert not set(ids) & {0x041, 0x042, 0x043, 0x050}
    assert [motors.encode_motor(WheelCommand(i, 0.0)).arbitration_id for i in range(4)] == [
        0x110, 0x111, 0x112, 0x113]


def test_state_enum_matches_the_dbc():
    for name in ("TiltStatus", "WheelStatus_RL"):
        choices = motors.database().get_message_by_name(name).get_signal_by_name("State").choices
        assert {int(k): str(v) for k, v in choices.items()} == {s.value: s.name.title() for s in DriverState}


@pytest.mark.parametrize("message", [
    BusSync(123456789, 7),
    TiltStatus(-12.34, 16777215, DriverState.FAULT, TiltFault.ENCODER | TiltFault.UNDERVOLTAGE),
    TiltCommand(90.0, 0.35),
    WheelCommand(3, -2.198),
    WheelStatus(0, 2147483647, 0, DriverState.HOLDING, WheelFault(15)),
])
def test_round_trips(message):
    assert motors.decode_motor(motors.encode_motor(message)) == message


@settings(max_examples=100, deadline=None)
@given(st.integers(-18000, 18000), st.integers(0, (1 << 24) - 1), st.sampled_from(DriverState),
       st.integers(0, 63))
def test_tilt_status_round_trip(centideg, t_ms, state, faults):
    status = TiltStatus(centideg / 100, t_ms, state, TiltFault(faults))
    back = motors.decode_motor(motors.encode_motor(status))
    assert back.angle_deg == pytest.approx(status.angle_deg, abs=1e-9)
    assert (back.t_ms, back.state, back.faults) == (t_ms, state, TiltFault(faults))


def test_resolution_is_a_hundredth_of_a_degree():
    assert motors.decode_motor(motors.encode_motor(TiltCommand(45.006))).target_deg == pytest.approx(45.01)
    assert motors.decode_motor(motors.encode_motor(TiltStatus(20.004, 0))).angle_deg == pytest.approx(20.0)


@pytest.mark.parametrize(("message", "signal"), [
    (TiltCommand(181.0), r"TiltCommand.TargetAngle=181.0: allowed 0..180 deg"),
    (TiltCommand(45.0, 60.0), r"RateLimit"),
    (WheelCommand(0, 31.0), r"WheelCommand_FL.TargetSpeed=31.0: allowed -30..30 rad/s"),
    (WheelStatus(2, 1 << 31, 0), r"EncoderCounts"),
    (TiltStatus(0.0, 1 << 24), r"DeviceTime"),
    (TiltCommand(float("nan")), r"TargetAngle"),
])
def test_out_of_range_refused(message, signal):
    with pytest.raises(ConfigError, match=signal):
        motors.encode_motor(message)


def test_unknown_wheel_refused():
    with pytest.raises(ConfigError, match="FL, FR, RL, RR"):
        motors.encode_motor(WheelCommand(4, 0.0))


@pytest.mark.parametrize("frame", [
    CanFrame(0x041, bytes(6)),  # an AMU frame
    CanFrame(0x100, bytes(3)),  # too short
    CanFrame(0x101, bytes.fromhex("204E000000000000")),  # MeasuredAngle 20000 = 200 deg > 180
    CanFrame(0x120, bytes.fromhex("0000000000000009")),  # State 9 is no state
])
def test_bad_frames_refused(frame):
    with pytest.raises(ProtocolError) as info:
        motors.decode_motor(frame)
    assert info.value.raw == frame.data


def test_tilt_sample():
    sample = TiltStatus(90.0, 10).sample(t_s=0.5)
    assert sample.t_s == 0.5 and sample.tilt_rad == pytest.approx(1.5707963267948966)
