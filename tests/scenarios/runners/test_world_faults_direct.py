"""World faults in direct mode: a short drive with a stalled wheel, a soft-soil patch and a rock impact.

The in-process runner arms the scenario's world faults at the onboard's first command; the truth
records what the world did (the imposed slip, the spike) and the stalled wheel's encoder stands still.
"""

from __future__ import annotations

import numpy as np
import pytest

from bench.rover.dims import WHEEL_NAMES
from bench.world_faults import IMPACT_S
from estimator.protocols.samples import WheelSample
from scenarios.format.loader import load_scenario
from scenarios.runners import direct
from scenarios.runners.in_process import InProcessDevices

SCENARIO = """\
[scenario]
name = "world_faults"
description = "a short drive with world faults"
duration_s = 8.0
seed = 3
mode = "direct"

[terrain]
kind = "flat"

[rover]
build = "four_wheel"
speed_m_s = 0.02

[tilt]
reference = "none"
plan = "hold"
start_deg = 90.0

[attitude_error]
mode = "none"

[disturbance]
kind = "none"

[[faults]]
target = "world"
kind = "wheel_stall"
wheel = "FL"
start_s = 3.5
duration_s = 2.0

[[faults]]
target = "world"
kind = "soft_soil"
span_m = [-0.4, 1.0]
slip = 0.6
start_s = 1.0

[[faults]]
target = "world"
kind = "rock_impact"
spike_deg = 5.0
start_s = 6.5
"""
STALL = (3.5, 5.5)
SOIL_FROM_S = 1.0
IMPACT_AT_S = 6.5
SOIL_SLIP = 0.6 / 2
"""The front wheels (y = 0..0.16 m over the drive) are in the patch, the rear ones (a wheel base
behind, y = -0.8..-0.64 m) are not: half the rover."""


@pytest.fixture(scope="module")
def faulted_run(tmp_path_factory):
    """The run, its truth's rover channel, the wheel samples the onboard got, the plan's origin."""
    path = tmp_path_factory.mktemp("world_faults") / "world_faults.toml"
    path.write_text(SCENARIO, encoding="utf-8")
    scn = load_scenario(str(path))
    wheels: list[WheelSample] = []
    route = InProcessDevices.route

    def spy(self, samples):
        wheels.extend(s for s in samples if isinstance(s, WheelSample))
        route(self, samples)

    InProcessDevices.route = spy
    try:
        run = direct.simulate_run(scn)
    finally:
        InProcessDevices.route = route
    try:
        rover = run.bench.world.truth.channel("rover")
    finally:
        run.bench.close()
    return run, rover, wheels, run.fault_plan.origin_s


def test_the_plan_is_armed_at_the_first_command_and_reports_each_fault(faulted_run):
    run, _, _, origin = faulted_run
    assert origin is not None
    report = {f["kind"]: f for f in run.fault_plan.report()}
    assert set(report) == {"wheel_stall", "soft_soil", "rock_impact"}
    assert report["wheel_stall"]["effects"]["wheels_stalled"] == 1
    assert report["wheel_stall"]["effects"]["encoder_counts_held"] > 0
    assert report["rock_impact"]["effects"] == {"impacts": 1}
    assert report["soft_soil"]["effects"]["truth_ticks_in_soil"] > 100


def test_the_stalled_wheel_encoder_stands_still_while_the_others_count(faulted_run):
    _, _, wheels, origin = faulted_run
    t = np.array([w.t_s for w in wheels]) - origin
    fl = np.array([w.counts[WHEEL_NAMES.index("FL")] for w in wheels], dtype=float)
    fr = np.array([w.counts[WHEEL_NAMES.index("FR")] for w in wheels], dtype=float)
    during = (t >= STALL[0] + 0.03) & (t < STALL[1])
    assert during.sum() > 90
    assert np.ptp(fl[during]) == 0, "the stalled wheel's encoder advanced"
    assert np.ptp(fr[during]) > 100, "the free wheel's encoder stood"
    after = t >= STALL[1] + 0.5
    assert np.all(np.diff(fl[after]) >= 0) and np.ptp(fl[after]) > 50, "the wheel did not turn again"
    # after the stall the held wheel is behind the free one by what it did not turn
    assert fr[after][-1] - fl[after][-1] == pytest.approx(np.ptp(fr[during]), abs=60)


def test_the_truth_records_the_soils_slip_where_the_wheels_are(faulted_run):
    _, rover, _, origin = faulted_run
    t = rover["t"] - origin
    before, inside = t < SOIL_FROM_S - 0.05, t >= SOIL_FROM_S + 0.05
    assert np.all(rover["slip_soil"][before] == 0.0)
    assert np.allclose(rover["slip_soil"][inside], SOIL_SLIP)
    assert np.allclose(rover["slip_profile"][inside], SOIL_SLIP), "the imposed slip is the soil's"
    # the body really slips by it: its 1 s slip once a second of soil has passed, away from the stall
    driving = (t >= SOIL_FROM_S + 1.2) & (t < STALL[0])
    assert driving.sum() > 5
    assert np.nanmean(rover["slip_1s"][driving]) == pytest.approx(SOIL_SLIP, abs=0.08)


def test_the_truth_records_the_rock_impact_at_its_time(faulted_run):
    _, rover, _, origin = faulted_run
    t = rover["t"] - origin
    window = (t >= IMPACT_AT_S) & (t <= IMPACT_AT_S + IMPACT_S)
    quiet = (t >= IMPACT_AT_S - 0.5) & (t < IMPACT_AT_S)
    peak = int(np.argmax(np.where(window, rover["impact_deg"], -np.inf)))
    assert rover["impact_deg"][peak] == pytest.approx(5.0, rel=0.06)
    assert t[peak] == pytest.approx(IMPACT_AT_S + IMPACT_S / 2, abs=0.02)
    for axis in ("roll", "pitch"):
        rise = np.degrees(rover[axis][peak] - np.mean(rover[axis][quiet]))
        assert rise == pytest.approx(rover["impact_deg"][peak], abs=0.3), axis
    assert np.all(rover["impact_deg"][~window] == 0.0)
