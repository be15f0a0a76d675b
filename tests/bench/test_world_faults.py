"""The world's faults (bench.world_faults): wheel names, refused wheels, an empty plan changing
nothing, a soil patch composed with the scenario's slip, and the impact's rotation about the ground."""

import numpy as np
import pytest

from bench.rotations import attitude_from_matrix, matrix_from_quat
from bench.rover.build import BASE_FROM_ROVER_M, RoverBuild
from bench.rover.drive import SlipProfile
from bench.world import World, WorldConfig
from bench.world_faults import IMPACT_S, wheel_code
from estimator.errors import ConfigError
from firmware_sim.fault_plan import FaultEvent, FaultPlan


def _armed(*events: FaultEvent) -> FaultPlan:
    plan = FaultPlan(events, seed=1)
    plan.arm(0.0)
    return plan


def test_wheel_names_in_either_spelling():
    assert wheel_code("front_left") == "FL" and wheel_code("RR") == "RR" and wheel_code("rr") == "RR"
    with pytest.raises(ConfigError, match="allowed: FL"):
        wheel_code("middle")


def test_a_stall_of_a_wheel_not_fitted_is_refused():
    with World(WorldConfig(build=RoverBuild.three_wheel())) as world, \
            pytest.raises(ConfigError, match="not fitted"):
        world.faults = _armed(FaultEvent(target="world", kind="wheel_stall", wheel="FL", duration_s=1.0))


def test_an_empty_plan_changes_no_value_of_the_truth():
    cfg = WorldConfig(slip=SlipProfile(((0.0, 0.0), (1.0, 0.3))))
    runs = []
    for plan in (None, _armed()):
        with World(cfg) as world:
            world.faults = plan
            world.run_until(2.0)
            runs.append(world.truth.channel("rover"))
    plain, planned = runs
    assert all(np.array_equal(plain[k], planned[k], equal_nan=True) for k in plain)


def test_soft_soil_composes_with_the_scenarios_slip():
    cfg = WorldConfig(slip=SlipProfile(((0.0, 0.5),)))
    with World(cfg) as world:
        world.faults = _armed(FaultEvent(target="world", kind="soft_soil", span_m=(-1.0, 1.0), slip=0.2))
        world.run_until(3.0)
        rover = world.truth.channel("rover")
    late = rover["t"] > 2.0
    assert np.allclose(rover["slip_soil"][late], 0.2)  # every wheel in the patch
    assert np.allclose(rover["slip_profile"][late], 1 - 0.5 * 0.8)
    assert np.mean(rover["slip_1s"][late]) == pytest.approx(0.6, abs=0.03)


def test_an_impact_turns_the_pose_about_the_rovers_ground_origin():
    with World(WorldConfig(speed_m_s=0.0)) as world:
        world.faults = _armed(FaultEvent(target="world", kind="rock_impact", spike_deg=4.0, start_s=0.5))
        world.run_until(0.5 + IMPACT_S / 2)
        t = world.clock.t_s
        pos, rot = world.rover_pose_at(t)
        base, quat = world.rover.base_pose()
        body = matrix_from_quat(np.asarray(quat))
    origin = np.asarray(base) + body @ BASE_FROM_ROVER_M
    assert np.allclose(pos[0], origin, atol=1e-9), "the ground point does not move"
    roll, pitch, _ = (np.degrees(float(a)) for a in attitude_from_matrix(rot[0]))
    body_roll, body_pitch, _ = (np.degrees(float(a)) for a in attitude_from_matrix(body))
    assert roll - body_roll == pytest.approx(4.0, abs=0.05)
    assert pitch - body_pitch == pytest.approx(4.0, abs=0.05)
