"""Build the bench (world and sensor models) for a scenario, and its timeline.

The timeline of every scenario: the rover stands while the LRF sweeps its whole tilt range
(the standing reference scan), stands while the tilt returns to the moving plan's start angle,
then drives for ``duration_s`` while the tilt follows the moving plan (one sweep, a hold, or a nod
back and forth between start_deg and end_deg). Shared by the direct and
the HIL runners, so both run the same world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bench.rover.build import RoverBuild
from bench.rover.drive import SlipProfile
from bench.rover.tilt_motor import Hold, MoveTo, TiltMotor, TiltMotorConfig
from bench.sensors.attitude import AttitudeErrorModelConfig, AttitudeSensorConfig, AttitudeSensorModel
from bench.sensors.lrf import LrfModel, LrfModelConfig
from bench.world import Disturbance, World, WorldConfig
from scenarios.format.schema import Scenario
from scenarios.format.timeline import (
    REFERENCE_FROM_DEG,
    REFERENCE_TO_DEG,
    Timeline,
    move_times,
    timeline_of,
)


@dataclass
class Bench:
    """The world of a scenario with its sensor models and timeline."""

    world: World
    tilt: TiltMotor
    lrf: LrfModel
    attitude: AttitudeSensorModel
    timeline: Timeline
    speed_m_s: float
    stops: tuple[tuple[float, float], ...] = ()

    def close(self) -> None:
        """Release the PyBullet client."""
        self.world.close()


def tilt_plan(scn: Scenario, tl: Timeline) -> list:
    """The bench tilt motor's plan over the whole timeline (the direct mode's controller)."""
    plan: list = []
    if scn.tilt.reference == "sweep":
        plan += [MoveTo(REFERENCE_FROM_DEG), MoveTo(REFERENCE_TO_DEG)]
    plan.append(MoveTo(scn.tilt.start_deg))
    plan.append(Hold(max(0.0, tl.move_start_s - sum(move_times(scn)))))
    if scn.tilt.plan == "sweep":
        plan.append(MoveTo(scn.tilt.end_deg, scn.tilt.rate_deg_s))
    elif scn.tilt.plan == "nod":
        plan += nod_moves(scn.tilt.start_deg, scn.tilt.end_deg, scn.tilt.rate_deg_s, scn.duration_s)
    return plan


def nod_moves(start_deg: float, end_deg: float, rate_deg_s: float, duration_s: float) -> list[MoveTo]:
    """Moves start -> end -> start ... at rate_deg_s, enough to cover duration_s (the nod plan)."""
    passes = math.ceil(duration_s * rate_deg_s / abs(end_deg - start_deg)) + 1
    return [MoveTo(end_deg if k % 2 == 0 else start_deg, rate_deg_s) for k in range(passes)]


def world_config(scn: Scenario, tl: Timeline) -> WorldConfig:
    """The world of a scenario; the drive starts standing (the runner sets the speed)."""
    build = RoverBuild.three_wheel() if scn.rover.build == "three_wheel" else RoverBuild()
    slip = SlipProfile(tuple((t + tl.move_start_s, s) for t, s in scn.slip.profile) or ((0.0, 0.0),))
    disturbance = None
    if scn.disturbance.kind == "hand":
        disturbance = Disturbance(amplitude_n=scn.disturbance.amplitude_n,
                                  period_s=scn.disturbance.period_s, start_s=tl.move_start_s)
    return WorldConfig(terrain_kind=scn.terrain.kind, terrain_seed=scn.seed_for("terrain"),
                       terrain_params=dict(scn.terrain.params), build=build, speed_m_s=0.0,
                       slip=slip, disturbance=disturbance, seed=scn.seed_for("rover"))


def attitude_error(scn: Scenario) -> AttitudeErrorModelConfig:
    """The bench's attitude-sensor error from the scenario's [attitude_error] table."""
    err = scn.attitude_error
    roll, pitch, yaw = err.bias_deg
    return AttitudeErrorModelConfig(
        mode="uniform" if err.mode == "uniform" else "none", bound_deg=err.bound_deg, axes=err.axes,
        bias_roll_deg=roll, bias_pitch_deg=pitch, bias_yaw_deg=yaw,
        noise_sigma_deg=err.noise_deg if err.mode == "gaussian" else 0.0,
        per_line_s=0.05 if err.per_line else None, seed=scn.seed_for("attitude"))


def build_bench(scn: Scenario, *, run_tilt_plan: bool = True) -> Bench:
    """World and sensors of a scenario; the tilt plan is loaded unless a controller drives it."""
    tl = timeline_of(scn)
    world = World(world_config(scn, tl))
    try:
        tilt = TiltMotor(TiltMotorConfig(initial_deg=REFERENCE_FROM_DEG))
        if run_tilt_plan:
            tilt.run_plan(tilt_plan(scn, tl))
        lrf = LrfModel(LrfModelConfig(range_noise_mm=scn.lrf.noise_mm, max_range_m=scn.lrf.max_range_m,
                                 seed=scn.seed_for("lrf")), tilt)
        attitude = AttitudeSensorModel(AttitudeSensorConfig(error=attitude_error(scn)))
        for sensor in (tilt, attitude, lrf):
            world.add_sensor(sensor)
    except Exception:
        world.close()
        raise
    return Bench(world, tilt, lrf, attitude, tl, scn.rover.speed_m_s, scn.rover.stops)


def drive_schedule(bench: Bench) -> None:
    """Drive from the moving part's start to its end, standing in its stops (direct mode's drive plan)."""
    t = bench.world.clock.t_s
    moving = bench.timeline.phase(t) == "moving"
    rel = t - bench.timeline.move_start_s
    stand = any(a <= rel < b for a, b in bench.stops)
    bench.world.drive.speed_m_s = bench.speed_m_s if moving and not stand else 0.0
