"""The onboard's checks of what arrives (estimator/onboard/data_checks.py), each at its stated limit."""

from __future__ import annotations

import math

import numpy as np

from estimator.onboard.clocks import DeviceClocks
from estimator.onboard.data_checks import (
    NO_ECHO_FRACTION,
    NOISE_ARM,
    SPECKLE_FRACTION,
    STEP_HOLD,
    STUCK_S,
    AmuKeeper,
    AttitudeChecks,
    FlaggedTimes,
    LineChecks,
    hole_fractions,
    no_echo_burst,
)
from estimator.protocols.samples import AttitudeSample, ScanLine, TiltSample


def _att(t: float, roll_deg: float = 0.0) -> AttitudeSample:
    return AttitudeSample(t, math.radians(roll_deg), 0.0, 0.0)


def test_the_stuck_check_arms_on_the_sensors_noise_and_flags_after_its_time():
    checks = AttitudeChecks()
    t = [0.02 * k for k in range(200)]
    for k in range(NOISE_ARM + 1):
        assert checks.judge(_att(t[k], 0.001 * (k % 2))) is None
    assert checks.armed
    verdicts = [checks.judge(_att(t[k], 0.5)) for k in range(NOISE_ARM + 1, 100)]
    first = verdicts.index("amu_stuck")
    assert abs(first * 0.02 - STUCK_S - 0.02) < 0.021  # the first flagged just past STUCK_S
    assert set(verdicts[first:]) == {"amu_stuck"}
    assert checks.judge(_att(t[100], 0.51)) is None, "a frame that differs ends it"


def test_a_noise_free_sensor_never_arms_the_stuck_check():
    checks = AttitudeChecks()
    assert all(checks.judge(_att(0.02 * k)) is None for k in range(500))
    assert not checks.armed


def test_a_spike_is_rejected_and_a_jump_that_holds_is_taken_as_real():
    seen: list[str] = []
    checks = AttitudeChecks(seen.append)
    assert checks.judge(_att(0.00, 1.0)) is None
    assert checks.judge(_att(0.02, 12.0)) == "amu_spike"  # 11 deg in 20 ms: faster than 500 deg/s
    assert checks.judge(_att(0.04, 1.1)) is None
    assert checks.judge(_att(0.06, 1.1 + 6.0)) is None  # 6 deg in 20 ms: the bench's +-3 deg draws
    assert checks.judge(_att(0.08, 1.1)) is None
    verdicts = [checks.judge(_att(0.10 + 0.02 * k, 60.0 + 0.01 * k)) for k in range(STEP_HOLD)]
    assert verdicts == ["amu_spike"] * (STEP_HOLD - 1) + [None] and seen[-1] == "amu_step"


def test_holes_of_no_echo_among_valid_ranges_make_a_burst_the_open_sky_does_not():
    floor = np.full(761, 1500)
    sky = np.where(np.arange(761) < 300, 1500, 1)  # the far half sees nothing: contiguous
    far = np.where(np.arange(761) % 2 == 0, 25000, 1)  # a grazing floor flickering at the range limit
    gaps = floor.copy()
    gaps[100:180] = 1  # rays through a gap of the terrain: one long hole (0.105 of the steps)
    rain = floor.copy()
    rain[::10] = 1  # 10 % of the echoes lost: speckle
    assert not any(no_echo_burst(r) for r in (floor, sky, far, gaps, np.ones(761)))
    assert hole_fractions(far) == (0.0, 0.0) and hole_fractions(gaps)[1] == 0.0
    assert hole_fractions(rain)[1] > SPECKLE_FRACTION and no_echo_burst(rain)
    dust = floor.copy()
    dust[np.random.default_rng(0).random(761) < 0.9] = 1  # 90 %: long holes, the speckle fades
    assert hole_fractions(dust)[0] > NO_ECHO_FRACTION and no_echo_burst(dust)
    checks = LineChecks()
    assert checks.judge(ScanLine(0.0, sky), 0.5) is None
    assert checks.judge(ScanLine(0.05, rain), 0.51) == "no_echo"


def test_a_repeated_scan_is_rejected_only_while_the_tilt_moved():
    checks = LineChecks()
    ranges = np.random.default_rng(1).integers(200, 5000, 761)
    assert checks.judge(ScanLine(0.0, ranges), 0.5) is None
    assert checks.judge(ScanLine(0.05, ranges.copy()), 0.5) is None, "a still scene may repeat"
    assert checks.judge(ScanLine(0.10, ranges.copy()), 0.5 + math.radians(0.35)) == "repeated_scan"
    assert checks.judge(ScanLine(0.15, ranges + 1), 0.5 + math.radians(0.7)) is None


def test_flagged_times_reach_one_amu_period_around_a_line():
    flagged = FlaggedTimes()
    for k in range(10):
        flagged.judged(0.02 * k, k == 5)
    assert flagged.checked_until_s == 0.18
    assert flagged.overlaps(0.115, 0.14) and flagged.overlaps(0.05, 0.081)
    assert not flagged.overlaps(0.125, 0.15) and not flagged.overlaps(0.0, 0.075)


def test_the_amu_start_is_resent_once_per_interval_only_while_the_bus_reports():
    now = [0.0]
    starts: list[float] = []
    keeper = AmuKeeper(lambda: starts.append(now[0]), lambda: now[0])
    keeper.fed(0, 0)
    now[0] = 2.0
    keeper.fed(0, 0)
    assert starts == [], "not before the bus reports (its first start is the app's)"
    keeper.fed(0, 3)
    now[0] = 2.5
    keeper.fed(0, 3)
    assert starts == []
    now[0] = 3.1
    keeper.fed(0, 3)
    assert starts == [3.1], "no attitude 1 s after the bus's first statuses: the start was lost, sent again"
    starts.clear()
    now[0] = 5.0
    keeper.fed(1, 3)
    for k in range(1, 40):
        now[0] = 5.0 + 0.1 * k
        keeper.fed(0, 0 if k < 20 else 3)  # the bus away for 2 s, then the motors report again
    assert [round(t, 1) for t in starts] == [7.0, 8.1]


def test_a_tilt_driver_clock_jumping_ahead_of_the_lrf_is_a_clock_jump():
    clocks = DeviceClocks(lambda: 4.0)
    line = ScanLine(0.0, np.ones(761))
    for k in range(20):
        clocks.cut_lines([ScanLine(0.05 * k, line.ranges_mm)])
        clocks.cut_samples([TiltSample(0.05 * k + 0.01, 0.5)])
    kept, cut = clocks.cut_samples([TiltSample(3.0, 0.5)])  # 2 s ahead while the LRF moved 50 ms
    assert clocks.reboot is None and kept, "the LRF has not moved since: not judged"
    clocks.cut_lines([ScanLine(1.0, line.ranges_mm)])
    kept, cut = clocks.cut_samples([TiltSample(6.0, 0.5)])
    assert clocks.reboot is not None and clocks.reboot.kind == "clock_jump" and cut == 1
    assert clocks.reboot.device == "tilt motor driver" and clocks.reboot.reason == "clock_jump"
