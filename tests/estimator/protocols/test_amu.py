"""AMU codec: golden frame from AMU.md, axis mapping to the project conventions, text line deframer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols import amu, slcan
from estimator.protocols.amu import AmuAccel, AmuAngles, AmuCommand, AmuRates, AmuTextDeframer, AmuTextSample
from estimator.protocols.slcan import CanFrame

GOLDEN = b"t04160A00F6FF0000\r"  # AMU.md


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


PROJECT_FROM_SENSOR = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])
"""X right = y_s, Y forward = x_s, Z up = -z_s."""


def test_golden_frame_in_sensor_axes():
    msg = amu.decode_amu(slcan.decode_frame(GOLDEN))
    assert msg == AmuAngles(10 / 128, -10 / 128, 0.0)
    assert slcan.encode_frame(amu.encode_amu(msg)) == GOLDEN


def test_golden_frame_mapped_to_project():
    sample = amu.attitude_sample(amu.decode_amu(slcan.decode_frame(GOLDEN)), t_s=2.0)
    assert sample.t_s == 2.0
    assert sample.roll_rad == pytest.approx(math.radians(10 / 128))
    assert sample.pitch_rad == pytest.approx(math.radians(-10 / 128))
    assert sample.yaw_rad == 0.0


def test_other_frames_and_scales():
    rates = CanFrame(0x042, bytes.fromhex("4000C0FF0100"))  # 64, -64, 1 counts
    assert amu.decode_amu(rates) == AmuRates(1.0, -1.0, 1 / 64)
    accel = CanFrame(0x043, bytes.fromhex("000000000020"))  # 0, 0, 8192 counts
    assert amu.decode_amu(accel) == AmuAccel(0.0, 0.0, 1.0)
    assert amu.accel_project_g(AmuAccel(0.0, 0.0, 1.0)) == (0.0, 0.0, -1.0)
    assert amu.encode_amu(AmuCommand(True)) == CanFrame(0x050, b"\x01\x01")
    assert amu.decode_amu(CanFrame(0x050, b"\x00\x00")) == AmuCommand(False)


@pytest.mark.parametrize("frame", [CanFrame(0x044, bytes(6)), CanFrame(0x041, bytes(8)),
                                   CanFrame(0x050, b"\x01"), CanFrame(0x041, is_remote=True, dlc=6)])
def test_foreign_frames_refused(frame):
    with pytest.raises(ProtocolError):
        amu.decode_amu(frame)


def test_range_errors_and_clipping():
    with pytest.raises(ConfigError, match="roll_deg"):
        amu.encode_amu(AmuAngles(300.0, 0.0, 0.0))
    assert amu.encode_amu(AmuAngles(300.0, -300.0, 0.0), clip=True).data[:4] == bytes.fromhex("FF7F0080")
    with pytest.raises(ConfigError, match="ax_g"):
        amu.encode_amu(AmuAccel(4.5, 0, 0))
    with pytest.raises(ConfigError, match="finite"):
        amu.encode_amu(AmuRates(math.nan, 0, 0))
    # yaw is wrapped into [-180, 180) before encoding (assumed yaw range)
    assert amu.decode_amu(amu.encode_amu(AmuAngles(0.0, 0.0, 190.0))).yaw_deg == -170.0


@settings(max_examples=100, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-1.4, 1.4), st.floats(-math.pi, math.pi))
def test_axis_mapping_preserves_the_rotation(phi, theta, psi):
    """Sensor NED attitude Rz(psi)Ry(theta)Rx(phi), seen in project axes, is level_from_rover."""
    sensor = _rz(psi) @ _ry(theta) @ _rx(phi)
    sample = amu.attitude_sample(AmuAngles(*np.degrees([phi, theta, psi])), t_s=0.0)
    project = _rz(sample.yaw_rad) @ _rx(sample.pitch_rad) @ _ry(sample.roll_rad)
    assert np.allclose(PROJECT_FROM_SENSOR @ sensor @ PROJECT_FROM_SENSOR.T, project, atol=1e-9)


def test_mapping_physical_meaning():
    nose_up = amu.attitude_sample(AmuAngles(0, 10, 0), 0.0)
    forward = _rz(nose_up.yaw_rad) @ _rx(nose_up.pitch_rad) @ _ry(nose_up.roll_rad) @ [0, 1, 0]
    assert forward[2] > 0  # the nose (project +Y) points up
    turn_right = amu.attitude_sample(AmuAngles(0, 0, 30), 0.0)  # sensor yaw about z down: to the right
    assert turn_right.yaw_rad == pytest.approx(-math.radians(30))
    right_down = amu.attitude_sample(AmuAngles(5, 0, 0), 0.0)
    right = _ry(right_down.roll_rad) @ [1, 0, 0]
    assert right[2] < 0 and right_down.roll_rad > 0  # right side down is positive roll


def test_inverse_mapping_round_trip():
    sample = amu.attitude_sample(AmuAngles(1.5, -2.5, 170.0), 1.0, AmuRates(0.5, -0.25, 3.0))
    angles, rates = amu.amu_from_attitude(sample)
    assert (angles.roll_deg, angles.pitch_deg, angles.yaw_deg) == pytest.approx((1.5, -2.5, 170.0))
    assert (rates.roll_dps, rates.pitch_dps, rates.yaw_dps) == pytest.approx((0.5, -0.25, 3.0))
    assert sample.yaw_rate == pytest.approx(-math.radians(3.0))


@settings(max_examples=100, deadline=None)
@given(st.integers(-32768, 32767), st.integers(-32768, 32767), st.integers(-23040, 23039))
def test_can_round_trip_exact_counts(a, b, c):
    msg = AmuAngles(a / 128, b / 128, c / 128)
    assert amu.decode_amu(amu.encode_amu(msg)) == msg


def test_assumptions_table_is_used():
    assert amu.RATE_HZ == 50.0
    assert amu.ASSUMPTIONS["frame_order"].value == (0x041, 0x042, 0x043)
    assert all(a.note for a in amu.ASSUMPTIONS.values())


# --- text line ---
LINE = b"1.5000,-2.2500,179.0000,0.1000,0.0000,-0.5000,0.0100,-0.0200,1.0000,0x0000\r"


def test_text_line_round_trip():
    sample = amu.decode_text_line(LINE)
    assert sample == AmuTextSample(1.5, -2.25, 179.0, 0.1, 0.0, -0.5, 0.01, -0.02, 1.0, 0)
    assert amu.encode_text_line(sample) == LINE
    assert amu.decode_text_line(b"0,0,0,0,0,0,0,0,1,0x0003").status == 3


@pytest.mark.parametrize("line", [b"1,2,3", b"1,2,3,4,5,6,7,8,9,0x0,11", b"a,0,0,0,0,0,0,0,1,0x0000",
                                  b"nan,0,0,0,0,0,0,0,1,0x0000", b"0,0,0,0,0,0,0,0,1,zz", b""])
def test_text_line_refused(line):
    with pytest.raises(ProtocolError):
        amu.decode_text_line(line)


def test_text_deframer_drops_and_counts():
    deframer = AmuTextDeframer()
    stream = LINE[20:] + LINE + b"1,2,3\r" + b"x" * 500 + b"\r" + LINE + b"\n" + LINE
    out = [s for b in stream for s in deframer.feed(bytes([b]))]
    assert out == [amu.decode_text_line(LINE)] * 3
    assert deframer.stats.bad_frames == 2 and deframer.stats.overflows == 1


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=400))
def test_text_deframer_fuzz(garbage):
    deframer = AmuTextDeframer()
    for sample in deframer.feed(garbage + LINE):
        assert all(math.isfinite(getattr(sample, n)) for n in ("roll_deg", "az_g"))
