"""The bench world: one PyBullet client with a terrain, the rover, its drive, sensors and truth.

``World.step()`` advances the physics one step and the simulated clock; plugged-in sensors
(``update(world, t_prev_s, t_now_s) -> list[samples]``) run after every step and their samples
go to ``world.outbox`` in time order. The wheel encoders are a built-in sensor (50 Hz). The
truth channel "rover" is recorded at 50 Hz, at exact multiples of its period, from the pose
interpolated between physics steps.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pybullet as p

from bench.clock import SimClock
from bench.pose_history import PoseHistory
from bench.rotations import attitude_from_matrix, attitude_one, matrix_from_quat
from bench.rover.build import BASE_FROM_ROVER_M, Rover, RoverBuild
from bench.rover.dims import DEFAULT_SPEED_M_S, TREAD_M, WHEEL_RADIUS_M
from bench.rover.drive import DriveController, SlipProfile, WheelEncoders
from bench.terrain.heightfield import make_terrain
from bench.truth import TruthLog
from bench.world_faults import FaultPlan, WorldFaults
from estimator.validation import (
    BadValueError,
    Problem,
    Validated,
    custom,
    instance,
    integer,
    number,
    numbers,
    show,
    text,
    type_name,
)


def _dot(a: list[float], b: list[float]) -> float:
    """a . b of two 3-vectors in floats (numpy's product of two float 3-vectors, bit for bit)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class Sensor(Protocol):
    """Anything the world calls after each physics step."""

    def update(self, world: World, t_prev_s: float, t_now_s: float) -> list: ...


@dataclass(frozen=True)
class Disturbance(Validated):
    """Scripted push on the chassis: F(t) = A (1 - cos(2 pi (t - t0) / T)) / 2 along a world direction."""

    amplitude_n: float = number(60.0, 0.0, 1000.0, doc="peak force (N)")
    period_s: float = number(4.0, 0.0, None, lo_open=True)
    point_m: tuple[float, float, float] = numbers((-TREAD_M / 2, 0.0, WHEEL_RADIUS_M), 3,
                                                  doc="where the force acts, in the chassis frame")
    direction: tuple[float, float, float] = numbers((0.0, 0.0, 1.0), 3, doc="world direction (any length)")
    start_s: float = number(0.0, doc="simulated time of the first push")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The direction is not the zero vector."""
        if not np.linalg.norm(values["direction"]) > 0:
            return [("direction", f"{values['direction']!r} is not allowed; allowed: a non-zero 3-vector")]
        return []

    def force_at(self, t_s: float) -> np.ndarray:
        """Force vector (N, world frame) at ``t_s``."""
        if t_s < self.start_s:
            return np.zeros(3)
        mag = self.amplitude_n * (1.0 - np.cos(2 * np.pi * (t_s - self.start_s) / self.period_s)) / 2
        return mag * np.asarray(self.direction, dtype=float) / np.linalg.norm(self.direction)


def _params(value: Any) -> dict:
    """A table of terrain parameters (checked by the terrain kind when the world is built)."""
    if not isinstance(value, Mapping):
        raise BadValueError(f"expected a table of terrain parameters, got {type_name(value)} {show(value)}")
    return dict(value)


@dataclass(frozen=True)
class WorldConfig(Validated):
    """Everything a world is built from."""

    terrain_kind: str = text("flat", nonempty=True, doc="terrain generator by name")
    terrain_seed: int = integer(0)
    terrain_params: dict = custom({}, _params, schema={"type": "object"})
    build: RoverBuild = instance(RoverBuild(), RoverBuild)
    start_xy: tuple[float, float] = numbers((0.0, 0.0), 2)
    start_yaw_rad: float = number(0.0)
    speed_m_s: float = number(DEFAULT_SPEED_M_S, 0.0, 0.2)
    slip: SlipProfile = instance(SlipProfile(), SlipProfile)
    disturbance: Disturbance | None = instance(None, Disturbance, optional=True)
    physics_hz: float = number(240.0, 60.0, 2000.0)
    solver_iterations: int = integer(30, 1, 500)
    seed: int = integer(0)
    encoder_hz: float = number(50.0, 0.0, None, lo_open=True)
    counts_per_rev: int = integer(4096, 1)
    truth_hz: float = number(50.0, 0.0, None, lo_open=True)
    history_s: float = number(1.5, 1.0, None, doc="simulated seconds of pose history kept")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The truth is recorded at most once per physics step."""
        if values["truth_hz"] > values["physics_hz"]:
            return [("truth_hz", f"{values['truth_hz']!r} is out of range; allowed 0 < value <= physics_hz "
                                 f"({values['physics_hz']!r})")]
        return []


class World:
    """One simulated world in its own PyBullet DIRECT client."""

    def __init__(self, config: WorldConfig) -> None:
        self.config = config
        self.dt_s = 1.0 / config.physics_hz
        self.terrain = make_terrain(config.terrain_kind, config.terrain_seed, **config.terrain_params)
        self.client_id = p.connect(p.DIRECT)
        try:
            self._setup_physics()
        except Exception:
            p.disconnect(self.client_id)
            raise
        self.clock = SimClock()
        self.truth = TruthLog()
        self.outbox: list = []
        self.sensors: list[Sensor] = []
        self.history = PoseHistory(int(np.ceil(config.history_s * config.physics_hz)) + 2)
        self.history.append(0.0, *self.rover.base_pose())
        self.drive = DriveController(config.speed_m_s, config.slip)
        self.wheel_rate_rad_s = 0.0
        """The rate the drive last set on the wheel joints."""
        self._faults: WorldFaults | None = None
        self.encoders = WheelEncoders(self.drive, config.build.wheels, config.encoder_hz,
                                      config.counts_per_rev)
        self._start_truth()
        self.add_sensor(self.encoders)

    def _setup_physics(self) -> None:
        """Gravity, solver, terrain body, rover dropped and settled."""
        cid = self.client_id
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt_s,
                                    numSolverIterations=self.config.solver_iterations,
                                    enableConeFriction=0, deterministicOverlappingPairs=1,
                                    physicsClientId=cid)
        self.terrain_body_id = self.terrain.add_to(cid)
        cfg = self.config
        self.rover = Rover(cid, cfg.build, self.terrain, cfg.start_xy, cfg.start_yaw_rad)
        self.settle_s = self.rover.settle(dt_s=self.dt_s)

    def _start_truth(self) -> None:
        """Reference pose at t = 0 and the first truth record."""
        pos, rot = self.history.pose_one(0.0)
        self._last_pos = pos
        heading = np.array([rot[0][1], rot[1][1], 0.0])
        self._start_pos, self._heading0 = pos, (heading / np.linalg.norm(heading)).tolist()
        self._travel_m = 0.0
        self._path_m = 0.0
        self._window: deque = deque(maxlen=round(self.config.truth_hz) + 1)
        self._truth_period_s = 1.0 / self.config.truth_hz
        self._next_tick = 0
        self._tick(0.0)

    @property
    def faults(self) -> FaultPlan | None:
        """The run's fault plan whose world faults this world applies (None: none)."""
        return None if self._faults is None else self._faults.plan

    @faults.setter
    def faults(self, plan: FaultPlan | None) -> None:
        """Apply this plan's world faults from the next step (ConfigError for a wheel not fitted)."""
        self._faults = None if plan is None else WorldFaults(plan, self.config.build.wheels)

    def add_sensor(self, sensor: Sensor) -> None:
        """Plug in a sensor; it is called after each physics step from now on."""
        self.sensors.append(sensor)
        self._emit(sensor.update(self, self.clock.t_s, self.clock.t_s))

    def _emit(self, samples: list) -> None:
        """Append samples to the outbox, in time order."""
        self.outbox.extend(sorted(samples, key=lambda s: s.t_s))

    def drain(self) -> list:
        """Take every sample produced since the last drain."""
        out, self.outbox = self.outbox, []
        return out

    def step(self) -> float:
        """Advance the physics one step and the clock; run the sensors; return the new time."""
        t_prev = self.clock.t_s
        dist = self.config.disturbance
        if dist is not None:
            pos, quat = self.rover.base_pose()
            rot = matrix_from_quat(np.asarray(quat))
            point = np.asarray(pos) + rot @ (np.asarray(dist.point_m) + BASE_FROM_ROVER_M)
            p.applyExternalForce(self.rover.body_id, -1, dist.force_at(t_prev).tolist(), point.tolist(),
                                 p.WORLD_FRAME, physicsClientId=self.client_id)
        p.stepSimulation(physicsClientId=self.client_id)
        t_now = self.clock.advance(self.dt_s)
        faults = self._faults
        if faults is None:
            self.history.append(t_now, *self.rover.base_pose())
        else:
            faults.after_physics(self, t_prev, t_now)
            self.history.append(t_now, *faults.spiked_pose(t_now, *self.rover.base_pose()))
        while (self._next_tick) * self._truth_period_s <= t_now + 1e-9:
            self._tick(self._next_tick * self._truth_period_s)
        samples = []
        for sensor in self.sensors:
            samples.extend(sensor.update(self, t_prev, t_now))
        if samples:
            self._emit(samples)
        return t_now

    def run_until(self, t_s: float) -> None:
        """Step until the clock reaches ``t_s`` (to within half a step)."""
        while self.clock.t_s < t_s - 0.5 * self.dt_s:
            self.step()

    def _tick(self, t_s: float) -> None:
        """Truth record and drive servo update at one truth tick."""
        pos, rot = self.history.pose_one(t_s)  # floats: numpy's 3-vector dot products and norms, in scalars
        step = [a - b for a, b in zip(pos, self._last_pos, strict=True)]
        self._travel_m += _dot(step, [r[1] for r in rot])
        self._path_m += math.sqrt(_dot(step, step))
        self._last_pos = pos
        faults = self._faults
        if faults is not None:
            self.drive.soil_slip = faults.soil_slip(t_s, np.array(pos), np.array(rot))
        rate = self.drive.update(t_s, self._travel_m)
        self.wheel_rate_rad_s = rate
        if faults is not None and faults.stalled:
            faults.apply_joints(self)
        else:
            self.rover.set_wheel_rates(rate)
        commanded = self.drive.commanded_travel_m
        self._window.append((self._travel_m, commanded))
        d_travel, d_cmd = (self._window[-1][i] - self._window[0][i] for i in (0, 1))
        vel, _ = self.rover.velocity()
        v_cmd = self.drive.speed_m_s
        roll, pitch, yaw = attitude_one(rot)
        forward = [a - b for a, b in zip(pos, self._start_pos, strict=True)]
        self.truth.record(
            "rover", t_s, x=pos[0], y=pos[1], z=pos[2], roll=roll, pitch=pitch, yaw=yaw,
            slip_inst=1.0 - _dot(vel.tolist(), [r[1] for r in rot]) / v_cmd if v_cmd > 0 else np.nan,
            slip_1s=1.0 - d_travel / d_cmd if d_cmd > 0 else np.nan,
            slip_profile=self.drive.imposed_slip(t_s), slip_soil=self.drive.soil_slip,
            impact_deg=0.0 if faults is None else faults.impact_deg(t_s), travel_m=self._travel_m,
            path_m=self._path_m, forward_m=_dot(forward, self._heading0), commanded_m=commanded)
        self._next_tick += 1

    def rover_pose_at(self, t_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """world_from_rover at times within the last second: positions (N, 3), rotations (N, 3, 3)."""
        return self.history.rover_pose_at(t_s)

    def rover_frames_at(self, t_s: np.ndarray | float) -> np.ndarray:
        """The rover frame at times within the last second, (N, 12): origin, x, y, z axes (PoseHistory)."""
        return self.history.rover_frames_at(t_s)

    def true_attitude_at(self, t_s: np.ndarray | float) -> tuple:
        """(roll, pitch, yaw) in rad at ``t_s`` (floats for a scalar time, arrays otherwise)."""
        _, rot = self.history.rover_pose_at(t_s)
        angles = attitude_from_matrix(rot)
        return tuple(float(a[0]) for a in angles) if np.ndim(t_s) == 0 else angles

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self.client_id is not None and p.isConnected(physicsClientId=self.client_id):
            p.disconnect(physicsClientId=self.client_id)
        self.client_id = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
