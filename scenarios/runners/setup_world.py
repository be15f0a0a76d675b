"""Build the bench (world and sensor models) for a scenario, shared by the direct and HIL runners.

The plan of every scenario (the rover stands while the LRF sweeps its whole tilt range, the standing
reference scan, stands while the tilt returns to the moving plan's start angle, then drives for
``duration_s`` while the tilt follows the moving plan) is played by the onboard controller
(estimator.onboard.controller) in both modes; the bench only answers its commands. ``Bench.timeline``
starts as the nominal timeline (scenarios.format.timeline) and a runner replaces it by the
controller's own phases once the run is over.
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.rover.build import RoverBuild
from bench.rover.drive import SlipProfile
from bench.rover.tilt_motor import TiltMotor, TiltMotorConfig
from bench.sensors.attitude import AttitudeErrorModelConfig, AttitudeSensorConfig, AttitudeSensorModel
from bench.sensors.lrf import LrfModel, LrfModelConfig
from bench.sensors.lrf_model import error_model
from bench.world import Disturbance, World, WorldConfig
from scenarios.format.schema import Scenario
from scenarios.format.timeline import (
    REFERENCE_FROM_DEG,
    Timeline,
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
        per_line_s=LrfModelConfig.rotation_s if err.per_line else None, seed=scn.seed_for("attitude"))


def build_bench(scn: Scenario) -> Bench:
    """World and sensors of a scenario, standing, the tilt at the reference sweep's start.

    Nothing moves by itself: in both modes the onboard controller plays the plan through the tilt
    and wheel backends (HIL: over the emulators' CAN bus; direct: scenarios.runners.in_process).
    """
    tl = timeline_of(scn)
    world = World(world_config(scn, tl))
    try:
        tilt = TiltMotor(TiltMotorConfig(initial_deg=REFERENCE_FROM_DEG))
        lrf = LrfModel(LrfModelConfig(range_noise_mm=scn.lrf.noise_mm, max_range_m=scn.lrf.max_range_m,
                                      seed=scn.seed_for("lrf"),
                                      error=error_model(scn.lrf.preset, scn.lrf.params)), tilt)
        attitude = AttitudeSensorModel(AttitudeSensorConfig(error=attitude_error(scn)))
        for sensor in (tilt, attitude, lrf):
            world.add_sensor(sensor)
    except Exception:
        world.close()
        raise
    return Bench(world, tilt, lrf, attitude, tl, scn.rover.speed_m_s, scn.rover.stops)
