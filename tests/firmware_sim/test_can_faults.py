"""The scheduled CAN, AMU, tilt and wheel faults on the real devices: each at its time, never outside it."""

from __future__ import annotations

import itertools
import math

import pytest

from estimator.protocols.amu import decode_text_line
from estimator.protocols.motors import DriverState, TiltCommand, WheelCommand, encode_motor
from firmware_sim.amu_text import AmuTextDevice
from firmware_sim.backends import ManualClock
from firmware_sim.can.motors import wheel_index
from firmware_sim.can.slcan_adapter import FLAG_RX_FIFO_FULL, FLAGS_BUS_OFF, FLAGS_ERROR_PASSIVE
from firmware_sim.fault_plan import FaultEvent, FaultPlan
from firmware_sim.faults import CanFaults, CanFaultState
from tests.firmware_sim.can_fault_rig import (
    CanRig,
    SwayingAmu,
    angles,
    binomial_bounds,
    tilt_statuses,
    wheel_statuses,
)


def fault(target: str, kind: str, start_s: float, **kw: object) -> FaultEvent:
    return FaultEvent(target=target, kind=kind, start_s=start_s, **kw)


def effects(rig: CanRig, index: int = 0) -> dict[str, int]:
    return dict(rig.plan.faults[index].effects)


def host_times(rig: CanRig) -> list[float]:
    """Bus times of the frames the host got (the adapter's millisecond stamps, timestamps on)."""
    return [int(line[-5:-1], 16) / 1000.0 for line in rig.host.lines if line[:1] == b"t"]


# can.bus_off / can.error_passive -------------------------------------------------------------------

def test_bus_off_cuts_both_ways_for_its_window_and_the_flags_say_so():
    rig = CanRig([fault("can", "bus_off", 1.0, duration_s=0.5)], timestamps=True)
    rig.start_amu()
    rig.run_to(1.2)
    assert rig.flags() == FLAGS_BUS_OFF == 0xA4
    rig.host_sends(encode_motor(TiltCommand(40.0, 7.0)))  # during bus-off: never reaches the tilt driver
    tilt = rig.motors.drivers[0]
    assert tilt.commands == 0
    rig.run_to(2.0)
    times = host_times(rig)
    assert times and not any(1.0 <= t < 1.5 for t in times)
    assert any(t < 1.0 for t in times) and min(t for t in times if t >= 1.0) == pytest.approx(1.5)
    assert rig.flags() == FLAGS_BUS_OFF  # latched: the first read after the fault still tells of it
    assert rig.flags() == 0
    rig.host_sends(encode_motor(TiltCommand(40.0, 7.0)))
    assert tilt.commands == 1
    silenced = effects(rig)["frames_silenced"]
    assert silenced == 25 * (5 + 3)  # 25 cycles of 5 statuses and 3 AMU frames
    assert effects(rig)["host_frames_silenced"] == 1 and effects(rig)["status_reads"] == 1


def test_error_passive_lets_frames_pass_and_the_flags_say_so():
    rig = CanRig([fault("can", "error_passive", 0.5, duration_s=0.5)])
    rig.start_amu()
    rig.run_to(0.7)
    assert rig.flags() == FLAGS_ERROR_PASSIVE == 0x24
    rig.run_to(1.2)
    assert rig.flags() == 0
    assert len(rig.host.frames()) == len([f for f, _ in rig.recorder.frames if f.arbitration_id != 0x050])
    assert effects(rig) == {"status_reads": 1}


def test_a_frame_the_host_side_cannot_take_is_lost_counted_and_flagged():
    rig = CanRig()
    rig.run_to(0.1)
    assert rig.flags() == 0
    rig.host.accept = False
    rig.run_to(0.2)
    assert rig.adapter.frames_lost == 5 * 5  # 0.12 .. 0.2: five cycles of five statuses
    rig.host.accept = True
    assert rig.flags() == FLAG_RX_FIFO_FULL
    assert rig.flags() == 0


# can.drop / duplicate / delay ----------------------------------------------------------------------

def _drop_run(seed: int) -> tuple[CanRig, list[tuple[int, float]]]:
    rig = CanRig([fault("can", "drop", 1.0, duration_s=4.0, rate=0.2)], seed=seed)
    rig.start_amu()
    rig.run_to(6.0)
    return rig, [(f.arbitration_id, round(t, 6)) for f, t in rig.recorder.frames]


def test_drop_at_a_rate_in_its_window_only_within_binomial_bounds_and_reproducible():
    rig, carried = _drop_run(seed=7)
    inside = [t for _, t in carried if 1.0 <= t < 5.0]
    offered = 200 * 8  # 200 cycles of 5 statuses and 3 AMU frames in [1, 5)
    dropped = effects(rig)["frames_dropped"]
    assert offered - len(inside) == dropped
    lo, hi = binomial_bounds(offered, 0.2)
    assert lo <= dropped <= hi
    assert len([t for _, t in carried if 0.02 <= t < 1.0]) == 49 * 8  # none lost before the window
    assert _drop_run(seed=7)[1] == carried
    assert _drop_run(seed=8)[1] != carried


def test_duplicate_delivers_twice_in_a_row_at_a_rate():
    rig = CanRig([fault("can", "duplicate", 1.0, duration_s=2.0, rate=0.1)], seed=3)
    rig.start_amu()
    rig.run_to(4.0)
    frames = rig.recorder.frames
    twins = sum(1 for a, b in itertools.pairwise(frames) if a == b)
    assert twins == effects(rig)["frames_duplicated"]
    lo, hi = binomial_bounds(100 * 8, 0.1)
    assert lo <= twins <= hi
    assert all(1.0 <= t < 3.0 for (a, t), b in itertools.pairwise(frames) if (a, t) == b)


def test_delay_delivers_later_in_bus_order_after_the_frames_before_its_time():
    rig = CanRig([fault("can", "delay", 1.0, duration_s=1.0, rate=0.05, delay_s=0.1)], seed=1)
    rig.start_amu()
    rig.run_to(3.0)
    times = [t for _, t in rig.recorder.frames]
    assert times == sorted(times)  # delivered at t + delay, in bus order
    late = [(status.t_ms / 1000.0, t) for f, t in rig.recorder.frames for status in tilt_statuses([f])
            if t - status.t_ms / 1000.0 > 1e-6]
    assert late and all(t - stamp == pytest.approx(0.1) and 1.0 <= stamp < 2.0 for stamp, t in late)
    delayed = effects(rig)["frames_delayed"]
    lo, hi = binomial_bounds(50 * 8, 0.05)
    assert lo <= delayed <= hi and delayed >= len(late)
    assert rig.bus.frames_held == 0


# amu.* ------------------------------------------------------------------------------------------

def amu_cycles(rig: CanRig) -> list[tuple[float, object]]:
    return [(round(t, 6), angles(f)) for f, t in rig.bus_frames(0x041)]


def test_amu_silent_sends_no_cycle_in_its_window():
    rig = CanRig([fault("amu", "silent", 0.5, duration_s=0.3)])
    rig.start_amu()
    rig.run_to(1.0)
    times = [t for t, _ in amu_cycles(rig)]
    assert not any(0.5 <= t < 0.8 for t in times) and 0.48 in times and 0.8 in times
    assert effects(rig) == {"frames_silenced": 15 * 3}


def test_amu_reboot_stops_the_output_until_the_next_start_and_restarts_its_counter():
    rig = CanRig([fault("amu", "reboot", 0.5)])
    rig.start_amu()
    rig.run_to(1.0)
    assert max(t for t, _ in amu_cycles(rig)) == pytest.approx(0.48)
    assert not rig.amu.running and rig.amu.cycles == 0 and rig.amu.reboots == 1
    rig.start_amu()  # at 1.0
    rig.run_to(1.5)
    assert [t for t, _ in amu_cycles(rig) if t > 0.5][:2] == [1.0, 1.02]
    assert rig.amu.cycles == 26 and rig.amu.reboots == 1
    assert effects(rig) == {"outputs_stopped": 1}


def test_amu_stuck_repeats_the_last_cycle_before_it():
    rig = CanRig([fault("amu", "stuck", 0.5, duration_s=0.2)])
    rig.start_amu()
    rig.run_to(1.0)
    cycles = dict(amu_cycles(rig))
    assert all(cycles[round(0.5 + 0.02 * k, 6)] == cycles[0.48] for k in range(10))
    assert cycles[0.7] != cycles[0.48]
    assert effects(rig) == {"frames_stuck": 10 * 3}


def test_amu_bias_shifts_roll_and_pitch_in_its_window_only():
    rig = CanRig([fault("amu", "bias", 0.5, duration_s=0.2, bias_deg=3.0)])
    clean = CanRig()
    for r in (rig, clean):
        r.start_amu()
        r.run_to(1.0)
    biased, truth = dict(amu_cycles(rig)), dict(amu_cycles(clean))
    for t, value in biased.items():
        shift = 3.0 if 0.5 <= t < 0.7 else 0.0
        assert value.roll_deg == pytest.approx(truth[t].roll_deg + shift, abs=0.01)
        assert value.pitch_deg == pytest.approx(truth[t].pitch_deg + shift, abs=0.01)
        assert value.yaw_deg == truth[t].yaw_deg
    assert [f for f, _ in rig.bus_frames(0x042)] == [f for f, _ in clean.bus_frames(0x042)]
    assert [f for f, _ in rig.bus_frames(0x043)] == [f for f, _ in clean.bus_frames(0x043)]
    assert effects(rig) == {"frames_biased": 10}


def test_amu_spike_once_hits_the_one_cycle_at_its_time():
    rig = CanRig([fault("amu", "spike", 0.51, spike_deg=10.0)])
    clean = CanRig()
    for r in (rig, clean):
        r.start_amu()
        r.run_to(1.0)
    spiked, truth = dict(amu_cycles(rig)), dict(amu_cycles(clean))
    changed = [t for t in spiked if spiked[t] != truth[t]]
    assert changed == [0.52]
    assert spiked[0.52].roll_deg == pytest.approx(truth[0.52].roll_deg + 10.0, abs=0.01)
    assert effects(rig) == {"frames_spiked": 1}


def test_amu_spike_at_a_rate_over_a_window():
    rig = CanRig([fault("amu", "spike", 1.0, spike_deg=-5.0, rate=0.25, duration_s=4.0)], seed=11)
    clean = CanRig()
    for r in (rig, clean):
        r.start_amu()
        r.run_to(6.0)
    spiked, truth = dict(amu_cycles(rig)), dict(amu_cycles(clean))
    changed = [t for t in spiked if spiked[t] != truth[t]]
    assert all(1.0 <= t < 5.0 for t in changed)
    lo, hi = binomial_bounds(200, 0.25)
    assert lo <= len(changed) <= hi and effects(rig) == {"frames_spiked": len(changed)}


# tilt.* / wheels.* -------------------------------------------------------------------------------

def test_tilt_and_wheel_silent_send_no_status_in_their_window():
    rig = CanRig([fault("tilt", "silent", 0.5, duration_s=0.2),
                  fault("wheels", "silent", 0.5, duration_s=0.2, wheel="front_right")])
    rig.run_to(1.0)
    tilt = [round(t, 6) for _, t in rig.bus_frames(0x101)]
    assert not any(0.5 <= t < 0.7 for t in tilt) and 0.48 in tilt and 0.7 in tilt
    fr = [round(t, 6) for _, t in rig.bus_frames(0x121)]
    assert not any(0.5 <= t < 0.7 for t in fr)
    assert len(rig.bus_frames(0x120)) == len(rig.bus_frames(0x122)) == 50  # the other wheels talk
    assert effects(rig, 0) == effects(rig, 1) == {"frames_silenced": 10}


def test_every_wheel_is_silent_when_no_wheel_is_named():
    rig = CanRig([fault("wheels", "silent", 0.5, duration_s=0.2)])
    rig.run_to(1.0)
    assert all(len(rig.bus_frames(0x120 + w)) == 40 for w in range(4))
    assert effects(rig) == {"frames_silenced": 40}


def test_tilt_stall_holds_the_motor_and_its_status_while_commanded():
    rig = CanRig([fault("tilt", "stall", 1.0, duration_s=1.0)], tilt_deg=60.0)
    rig.host_sends(encode_motor(TiltCommand(20.0, 7.0)))
    rig.run_to(1.0)
    rig.run_to(1.5)
    rig.host_sends(encode_motor(TiltCommand(30.0, 5.0)))  # held until the stall ends
    rig.run_to(2.0)
    assert rig.tilt.angle_deg() == pytest.approx(60.0 - 7.0, abs=0.01)
    rig.run_to(4.0)
    frames = [f for f, _ in rig.recorder.frames]
    by_time = {s.t_ms: s for s in tilt_statuses(frames)}
    held = [by_time[ms] for ms in range(1020, 2000, 20)]
    assert {s.angle_deg for s in held} == {53.0} and {s.state for s in held} == {DriverState.MOVING}
    assert by_time[3000].angle_deg == pytest.approx(53.0 - 5.0, abs=0.01)  # on to the later command
    assert effects(rig) == {"frames_stalled": 50, "commands_held": 1}


@pytest.mark.parametrize("wheel", ["FL", "front_left", None])
def test_wheel_stall_holds_the_encoder_and_resumes_from_there(wheel):
    rig = CanRig([fault("wheels", "stall", 1.0, duration_s=1.0, wheel=wheel)])
    for w in range(4):
        rig.host_sends(encode_motor(WheelCommand(w, 2.0)))
    rig.run_to(3.0)
    frames = [f for f, _ in rig.recorder.frames]
    fl = {s.t_ms: s for s in wheel_statuses(frames, 0)}
    rr = {s.t_ms: s for s in wheel_statuses(frames, 3)}
    assert {fl[ms].counts for ms in range(1000, 2000, 20)} == {fl[1000].counts}
    assert fl[1000].state == DriverState.MOVING
    assert fl[2000].counts == fl[1000].counts  # it turns again from where it stood, no jump
    assert fl[3000].counts - fl[2000].counts == pytest.approx(0.182 * 10000 * 1.0, abs=2)
    stalled_rr = len({rr[ms].counts for ms in range(1000, 2000, 20)}) == 1
    assert stalled_rr == (wheel is None)
    assert effects(rig)["frames_stalled"] == 50 * (4 if wheel is None else 1)


def test_wheel_names_long_and_short():
    assert [wheel_index(n) for n in ("FL", "fr", "rear_left", "RR", "middle")] == [0, 1, 2, 3, None]


def test_nothing_acts_before_the_plan_is_armed():
    rig = CanRig([fault("can", "bus_off", 0.0, duration_s=10.0)], armed=False)
    rig.start_amu()
    rig.run_to(0.5)
    assert rig.host.frames() and rig.flags() == 0 and rig.plan.report() == []


def test_the_configured_can_faults_still_lose_cycles():
    rig = CanRig()
    rig.amu.output.faults = CanFaultState(CanFaults(drop_frame_prob=0.5, silent_after_s=1.0, seed=2))
    rig.start_amu()
    rig.run_to(2.0)
    times = [t for t, _ in amu_cycles(rig)]
    assert times and max(times) < 1.0 and 15 <= len(times) <= 35  # about half of the 50 cycles before 1 s
    assert rig.amu.output.faults.dropped == 101 - len(times)


def test_the_text_output_takes_the_same_amu_faults():
    clock = ManualClock(0.0)
    plan = FaultPlan([fault("amu", "silent", 0.21, duration_s=0.1),
                      fault("amu", "bias", 0.41, duration_s=0.1, bias_deg=2.0), fault("amu", "reboot", 0.6)])
    plan.arm(0.0)
    dev = AmuTextDevice(SwayingAmu(clock), fault_plan=plan)
    lines: list[bytes] = []
    dev.connect(lines.append)
    dev.feed(b"t05020707\r")
    rolls = {}
    while clock() < 1.0 - 1e-9:
        n = len(lines)
        dev.tick(clock.advance(0.02))
        for line in lines[n:]:
            rolls[round(clock(), 3)] = decode_text_line(line).roll_deg
    assert not any(0.21 <= t < 0.31 for t in rolls) and max(rolls) < 0.6
    truth = {t: math.degrees(SwayingAmu(clock).attitude_at(t).roll_rad) for t in rolls}
    shift = {t: 2.0 if 0.41 <= t < 0.51 else 0.0 for t in rolls}
    assert all(rolls[t] == pytest.approx(truth[t] + shift[t], abs=1e-3) for t in rolls)
    assert not dev.running
    assert [f.effects for f in plan.faults] == [{"lines_silenced": 5}, {"lines_biased": 5},
                                                 {"outputs_stopped": 1}]
