"""Direct mode's samples and commands are the values the CAN codecs carry in HIL mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimator.drivers.can_assembly import AmuAssembler, BusClock, CanDevicesStats
from estimator.errors import ConfigError
from estimator.protocols.amu import DEG_PER_COUNT, decode_amu
from estimator.protocols.samples import AttitudeSample, ScanLine, TiltSample, WheelSample
from firmware_sim.can.amu import amu_frames
from firmware_sim.can.motors import device_time_ms
from scenarios.runners.wire import (
    wire_attitude,
    wire_sample,
    wire_tilt,
    wire_tilt_command,
    wire_wheel_speed_m_s,
)

TIMES_S = [0.02 * k for k in (1, 7, 333, 12_345)] + [0.1 + 0.2]


def attitude(t_s: float, k: int) -> AttitudeSample:
    """An attitude with values that fall between the AMU's counts."""
    return AttitudeSample(t_s, 0.0123457 * k, -0.0345679 * k, 1.2345679 - 0.3 * k,
                          0.001 * k, -0.002 * k, 0.0031)


@pytest.mark.parametrize("k", range(len(TIMES_S)))
def test_an_attitude_is_what_the_drivers_assembler_makes_of_the_amus_frames(k: int) -> None:
    sample = attitude(TIMES_S[k], k + 1)
    clock = BusClock()
    clock.status_time_s(0x101, device_time_ms(sample.t_s))  # the motor status of the same device time
    assembler = AmuAssembler(clock, CanDevicesStats())
    received = None
    for frame in amu_frames(sample):
        received = assembler.add(decode_amu(frame)) or received
    assert received is not None
    assert wire_attitude(sample) == received


def test_an_attitude_is_the_amus_frames_on_random_attitudes_and_rates_beyond_the_frames_range() -> None:
    rng = np.random.default_rng(11)
    for k in range(200):
        roll, pitch, yaw = rng.uniform(-math.pi, math.pi, 3)
        rates = rng.normal(0.0, 1.0 if k % 2 else 50.0, 3)  # every other one past the rate frame's clip
        sample = AttitudeSample(0.02 * k, roll, pitch, yaw, *rates)
        clock = BusClock()
        clock.status_time_s(0x101, device_time_ms(sample.t_s))
        assembler = AmuAssembler(clock, CanDevicesStats())
        received = None
        for frame in amu_frames(sample):
            received = assembler.add(decode_amu(frame)) or received
        assert wire_attitude(sample) == received


def test_an_attitude_moves_to_the_amus_counts_and_no_further() -> None:
    sample = attitude(0.5, 3)
    wired = wire_attitude(sample)
    for name in ("roll_rad", "pitch_rad"):
        counts = math.degrees(getattr(wired, name)) / DEG_PER_COUNT
        assert counts == pytest.approx(round(counts), abs=1e-6)
        assert abs(getattr(wired, name) - getattr(sample, name)) <= math.radians(DEG_PER_COUNT / 2) + 1e-12
    assert wired.roll_rad != sample.roll_rad


def test_a_tilt_is_the_drivers_status_in_hundredths_of_a_degree_at_whole_milliseconds() -> None:
    sample = TiltSample(t_s=0.1 + 0.2, tilt_rad=math.radians(41.23456))
    wired = wire_tilt(sample)
    assert math.degrees(wired.tilt_rad) == pytest.approx(41.23, abs=1e-9)
    assert wired.t_s == 0.3


def test_wheel_counts_keep_their_counts_and_take_the_device_time() -> None:
    sample = WheelSample(t_s=0.1 + 0.2, counts=(1, 2, None, 4))
    wired = wire_sample(sample)
    assert isinstance(wired, WheelSample)
    assert wired.counts == sample.counts and wired.t_s == 0.3
    assert wire_sample("a frame") == "a frame"


def test_a_scan_line_takes_the_scip_timestamps_milliseconds_and_keeps_its_ranges() -> None:
    line = ScanLine(t_s=32.050000000000004, ranges_mm=np.arange(761, dtype=np.int64), first_step=0, cluster=1)
    wired = wire_sample(line)
    assert isinstance(wired, ScanLine) and wired.t_s == 32.05
    assert np.array_equal(wired.ranges_mm, line.ranges_mm)


def test_a_wheel_speed_is_the_rate_the_wheel_driver_decodes_times_its_radius() -> None:
    speed = wire_wheel_speed_m_s(0.02)  # 0.21978 rad/s on the onboard's side, 0.220 on the wire
    assert speed == pytest.approx(0.220 * 0.091, abs=1e-12)
    assert speed != 0.02
    assert wire_wheel_speed_m_s(0.0) == 0.0


def test_a_tilt_command_is_the_target_and_rate_in_hundredths() -> None:
    assert wire_tilt_command(41.23456, 7.0049) == pytest.approx((41.23, 7.00), abs=1e-9)


def test_a_command_the_wire_cannot_carry_is_refused_as_the_driver_refuses_it() -> None:
    with pytest.raises(ConfigError, match="TargetSpeed"):
        wire_wheel_speed_m_s(5.0)  # 55 rad/s: beyond the DBC's +-30 rad/s
