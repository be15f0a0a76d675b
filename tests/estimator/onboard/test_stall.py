"""A motor driver whose reported position stands while the onboard commands it to move is a stalled fault."""

from __future__ import annotations

import math

from estimator.onboard.stall import NOT_STARTED_S, STALL_S, StallWatch, wheel_device
from estimator.protocols.samples import TiltSample, WheelSample

PERIOD_S = 0.02
COUNTS_PER_REV = 4096
RADIUS_M = 0.091
SPEED_M_S = 0.02
COUNTS_PER_S = SPEED_M_S / RADIUS_M / (2 * math.pi) * COUNTS_PER_REV


class Seen:
    """The faults a watch reports, with the device time of the status that made it report."""

    def __init__(self) -> None:
        self.t_s = 0.0
        self.faults: list[tuple[str, str, float]] = []

    def __call__(self, kind: str, device: str) -> None:
        self.faults.append((kind, device, self.t_s))


def _watch() -> tuple[StallWatch, Seen]:
    seen = Seen()
    return StallWatch(0.05, COUNTS_PER_REV, RADIUS_M, seen), seen


def _feed(watch: StallWatch, seen: Seen, samples: list[TiltSample | WheelSample]) -> None:
    """One poll per status (the first poll after a command gives it its time)."""
    for sample in samples:
        seen.t_s = sample.t_s
        watch.polled([sample])
        watch.sample(sample)


def _tilt(t0_s: float, angles_deg: list[float]) -> list[TiltSample | WheelSample]:
    return [TiltSample(t0_s + i * PERIOD_S, math.radians(a)) for i, a in enumerate(angles_deg)]


def _wheels(t0_s: float, n: int, rates: tuple[float, ...], start: int = 0) -> list[TiltSample | WheelSample]:
    """n wheel status sets from t0_s, each wheel counting at rates[i] counts per second."""
    return [WheelSample(t0_s + i * PERIOD_S, tuple(start + round(r * i * PERIOD_S) for r in rates))
            for i in range(n)]


def test_a_tilt_standing_short_of_its_target_is_stalled_within_the_stated_time():
    watch, seen = _watch()
    watch.commanded_tilt(20.0, 7.0)
    moving = [90.0 - 7.0 * PERIOD_S * i for i in range(100)]  # 2 s at 7 deg/s
    _feed(watch, seen, _tilt(0.0, moving + [moving[-1]] * 60))  # then it stands 1.2 s
    assert [(k, d) for k, d, _ in seen.faults] == [("stalled", "tilt")]
    stood_s = 100 * PERIOD_S - PERIOD_S  # the last moving status
    assert STALL_S - 1e-9 <= seen.faults[0][2] - stood_s <= STALL_S + PERIOD_S + 1e-9
    assert watch.tilt.stalled


def test_a_stalled_tilt_that_moves_again_ends_its_stall_and_a_new_stall_is_counted_again():
    watch, seen = _watch()
    watch.commanded_tilt(20.0, 7.0)
    angles = [60.0] * 60 + [60.0 - 7.0 * PERIOD_S * i for i in range(50)] + [53.0] * 40
    _feed(watch, seen, _tilt(0.0, angles))
    assert len(seen.faults) == 2
    assert watch.tilt.stalls == 2
    not_started, stopped = (t for _, _, t in seen.faults)
    assert abs(not_started - NOT_STARTED_S) < 1e-9, "it never moved: 1 s (its command may have been lost)"
    assert abs(stopped - (110 * PERIOD_S - PERIOD_S + STALL_S)) < PERIOD_S + 1e-9, "it moved, then stood"


def test_a_lost_command_sent_again_before_the_not_started_limit_is_no_stall():
    watch, seen = _watch()
    watch.commanded_tilt(20.0, 7.0)
    angles = [60.0] * 35 + [60.0 - 7.0 * PERIOD_S * i for i in range(50)]  # moves after the retry at 0.5 s
    _feed(watch, seen, _tilt(0.0, angles))
    watch.commanded_wheels(SPEED_M_S)
    lost = _wheels(2.0, 100, (0.0, COUNTS_PER_S, COUNTS_PER_S, COUNTS_PER_S))  # FL's command lost
    _feed(watch, seen, lost[:26])
    assert watch.wheels.resend_due(0.5), "the drive command is sent again"
    _feed(watch, seen, [WheelSample(s.t_s, (round(COUNTS_PER_S * (s.t_s - 2.52)), *s.counts[1:]))
                        for s in lost[26:]])
    assert seen.faults == []


def test_a_tilt_at_its_target_a_sweep_and_a_resent_command_raise_no_stall():
    watch, seen = _watch()
    watch.commanded_tilt(35.0, 7.0)
    _feed(watch, seen, _tilt(0.0, [35.02] * 200))  # holding within the tolerance: 4 s
    watch.commanded_tilt(50.0, 7.0)
    _feed(watch, seen, _tilt(4.0, [35.0 + 7.0 * PERIOD_S * i for i in range(100)]))
    assert seen.faults == []


def test_a_backlog_of_statuses_measured_before_the_command_reached_the_driver_is_no_stall():
    """An onboard 0.8 s behind its stream sends a command while handling an old status; the statuses read
    in the same poll and the next poll's backlog stand (the driver has not got it yet): no stall."""
    watch, seen = _watch()
    watch.commanded_tilt(20.0, 7.0)
    standing = _tilt(0.0, [20.0] * 50)  # at the old target, 1 s
    _feed(watch, seen, standing[:10])
    watch.commanded_tilt(35.0, 7.0)  # sent while handling the status at 0.18 s, the newest being 0.98 s
    for sample in standing[10:]:
        seen.t_s = sample.t_s
        watch.sample(sample)
    watch.polled(standing[-1:])  # the poll after the command: its newest status is the send's time
    _feed(watch, seen, _tilt(1.0, [20.0 + 7.0 * PERIOD_S * i for i in range(50)]))
    assert seen.faults == []


def test_a_slow_commanded_rate_is_judged_against_what_it_gives():
    watch, seen = _watch()
    watch.commanded_tilt(30.0, 0.1)  # 0.05 deg in 0.5 s: a stall is under a quarter of that
    _feed(watch, seen, _tilt(0.0, [20.0 + 0.1 * PERIOD_S * i for i in range(200)]))
    assert seen.faults == []


def test_a_wheel_whose_encoder_stands_while_commanded_is_stalled_naming_it():
    watch, seen = _watch()
    watch.commanded_wheels(SPEED_M_S)
    _feed(watch, seen, _wheels(0.0, 50, (COUNTS_PER_S,) * 4))
    assert seen.faults == []
    counts = _wheels(1.0, 60, (0.0, COUNTS_PER_S, COUNTS_PER_S, COUNTS_PER_S), start=142)
    _feed(watch, seen, counts)
    assert [(k, d) for k, d, _ in seen.faults] == [("stalled", wheel_device(0))] == [("stalled", "wheel_FL")]
    # counted from its last advance of a quarter of its commanded counts (0.125 s at this speed)
    assert STALL_S - 0.125 - 1e-9 <= seen.faults[0][2] - 1.0 <= STALL_S + PERIOD_S + 1e-9
    assert watch.wheels.stalled() == [0]
    assert watch.wheels.resend_due(0.5)  # the drive command is sent again (one may have been lost)
    assert not watch.wheels.resend_due(0.5)


def test_wheels_commanded_zero_in_a_stand_or_at_start_up_raise_no_stall():
    watch, seen = _watch()
    _feed(watch, seen, _wheels(0.0, 100, (0.0,) * 4))  # start-up: commanded 0, standing
    watch.commanded_wheels(SPEED_M_S)
    _feed(watch, seen, _wheels(2.0, 100, (COUNTS_PER_S,) * 4))
    watch.commanded_wheels(0.0)  # a stand
    _feed(watch, seen, _wheels(4.0, 100, (0.0,) * 4, start=286))
    assert seen.faults == []
    assert not watch.wheels.resend_due(0.5)


def test_a_wheel_spinning_up_and_lost_statuses_raise_no_stall():
    watch, seen = _watch()
    watch.commanded_wheels(SPEED_M_S)
    ramp = [WheelSample(i * PERIOD_S, (round(COUNTS_PER_S * min(1.0, i / 15) * i * PERIOD_S * 0.5),) * 4)
            for i in range(100)]  # reaches its speed in 0.3 s
    gappy = [s if i % 7 else WheelSample(s.t_s, (None, *s.counts[1:])) for i, s in enumerate(ramp)]
    _feed(watch, seen, gappy)
    assert seen.faults == []


def test_a_stalled_wheel_is_left_out_of_the_odometry_until_it_turns_again():
    watch, seen = _watch()
    watch.commanded_wheels(SPEED_M_S)
    _feed(watch, seen, _wheels(0.0, 50, (COUNTS_PER_S,) * 4))
    standing = _wheels(1.0, 40, (0.0, COUNTS_PER_S, COUNTS_PER_S, COUNTS_PER_S), start=142)
    _feed(watch, seen, standing)
    assert watch.usable(standing[-1]).counts == (None, *standing[-1].counts[1:])
    assert watch.usable(TiltSample(1.8, 0.5)) == TiltSample(1.8, 0.5)
    again = WheelSample(1.82, (142 + 40, *standing[-1].counts[1:]))  # turning again
    _feed(watch, seen, [again])
    assert watch.wheels.stalled() == [] and watch.usable(again) == again


def _emulated(fault_kind: str, target: str, commands, wheel: str | None = None):
    """The emulated drivers' statuses (firmware_sim) of a run with one scheduled stall from 1 s to 2 s."""
    from firmware_sim.fault_plan import FaultEvent
    from tests.firmware_sim.can_fault_rig import CanRig

    event = FaultEvent(target=target, kind=fault_kind, start_s=1.0, duration_s=1.0, wheel=wheel)
    rig = CanRig([event], tilt_deg=60.0)
    for frame in commands:
        rig.host_sends(frame)
    rig.run_to(3.0)
    return [f for f, _ in rig.recorder.frames]


def test_the_emulated_tilt_stall_is_noticed_stall_s_after_it_strikes_and_ends_with_it():
    from estimator.protocols.motors import TiltCommand, encode_motor
    from tests.firmware_sim.can_fault_rig import tilt_statuses

    frames = _emulated("stall", "tilt", [encode_motor(TiltCommand(20.0, 7.0))])
    watch, seen = _watch()
    watch.commanded_tilt(20.0, 7.0)
    _feed(watch, seen, [s.sample(s.t_ms / 1000.0) for s in tilt_statuses(frames)])
    assert [(k, d) for k, d, _ in seen.faults] == [("stalled", "tilt")]
    assert 1.0 + STALL_S - 1e-9 <= seen.faults[0][2] <= 1.0 + STALL_S + 2 * PERIOD_S + 1e-9
    assert not watch.tilt.stalled, "it moved on to its target after the stall"


def test_the_emulated_wheel_stall_is_noticed_naming_the_wheel():
    from estimator.protocols.motors import WheelCommand, encode_motor
    from estimator.protocols.samples import WheelSample
    from tests.firmware_sim.can_fault_rig import wheel_statuses

    frames = _emulated("stall", "wheels", [encode_motor(WheelCommand(w, 2.0)) for w in range(4)], wheel="FR")
    per_wheel = [{s.t_ms: s.counts for s in wheel_statuses(frames, w)} for w in range(4)]
    times = sorted(set.intersection(*(set(p) for p in per_wheel)))
    seen = Seen()
    watch = StallWatch(0.05, round(10000 * 2 * math.pi * RADIUS_M), RADIUS_M, seen)  # the rig: 10,000/m
    watch.commanded_wheels(2.0 * RADIUS_M)
    _feed(watch, seen, [WheelSample(ms / 1000.0, tuple(p[ms] for p in per_wheel)) for ms in times])
    assert [(k, d) for k, d, _ in seen.faults] == [("stalled", "wheel_FR")]
    assert 1.0 + STALL_S - 0.125 <= seen.faults[0][2] <= 1.0 + STALL_S + 2 * PERIOD_S + 1e-9
    assert watch.wheels.stalled() == []
