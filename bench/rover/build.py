"""The rover as a PyBullet multibody: chassis, mast mass, four driven wheels (or three and a stub).

Geometry (paper Table 2): tread 0.54 m, wheel base 0.8 m, wheel diameter 0.182 m. The wheels are
spheres of the wheel radius for the contact (robust rolling on a triangle mesh; width is not
modelled), on revolute joints about the rover's -X axis (positive rate drives forward) with
velocity motors, in the order front-left, front-right, rear-left, rear-right. The mast (tilt
motor and LRF, 1.48 m above the front axle) is a fixed link above the front axle, which puts the
centre of mass ahead of the middle. The three-wheel build of Experiment 2 replaces the
front-left wheel with a fixed low-friction skid whose bottom is ``stub_drop_m`` (4 cm) higher in
the body, so that corner rests lower and contact physics lean the rover to the left and nose
down. Attitude always comes from the contacts; the rover is dropped just above the terrain and
settles.

The rover frame (docs/conventions.md) is a fixed offset from the chassis base frame: the point
a wheel radius below the middle of the front axle (the front-wheel contact centre on level
ground); the three-wheel build keeps the same nominal point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from bench.rotations import attitude_matrix, matrix_from_quat, matrix_one
from bench.rover.dims import TREAD_M, WHEEL_BASE_M, WHEEL_NAMES, WHEEL_RADIUS_M, WHEEL_XY_M
from bench.terrain.heightfield import Terrain
from estimator.validation import BadValueError, Validated, custom, number, show

CHASSIS_HALF_M = (0.2, 0.5, 0.04)
"""Half extents of the chassis box (X, Y, Z)."""
CHASSIS_ABOVE_HUB_M = 0.06
"""Height of the chassis box centre (the base frame) above the wheel hubs."""
BASE_FROM_ROVER_M = np.array([0.0, WHEEL_BASE_M / 2, -(CHASSIS_ABOVE_HUB_M + WHEEL_RADIUS_M)])
"""The rover frame origin in the base frame (rotation: identity)."""
MAST_CENTRE_M = (0.0, WHEEL_BASE_M / 2, 0.45)
"""Centre of the mast's mass box in the base frame."""


def _wheels(value: Any) -> tuple[str, ...]:
    """3 or 4 distinct wheel names."""
    names = tuple(value) if isinstance(value, list | tuple) else ()
    if not 3 <= len(names) <= len(WHEEL_NAMES) or any(w not in WHEEL_NAMES for w in names) \
            or len(set(names)) != len(names):
        raise BadValueError(f"{show(value)} is not allowed; allowed: 3 or 4 distinct names of "
                            f"{', '.join(WHEEL_NAMES)}")
    return names


def _positive(default: float, doc: str = "") -> Any:
    """A number field > 0."""
    return number(default, 0.0, None, lo_open=True, doc=doc)


@dataclass(frozen=True)
class RoverBuild(Validated):
    """Which wheels are fitted, masses and friction of the rover."""

    wheels: tuple[str, ...] = custom(WHEEL_NAMES, _wheels, schema={
        "type": "array", "items": {"enum": list(WHEEL_NAMES)}, "uniqueItems": True, "minItems": 3})
    chassis_mass_kg: float = _positive(16.0)
    mast_mass_kg: float = _positive(5.0)
    wheel_mass_kg: float = _positive(1.5)
    wheel_friction: float = _positive(1.2)
    stub_drop_m: float = number(0.04, 0.0, WHEEL_RADIUS_M - 0.01, hi_open=True,
                                doc="how far the skid of a missing wheel sits below the hub")
    stub_friction: float = _positive(0.3)
    motor_torque_nm: float = _positive(30.0)

    @classmethod
    def three_wheel(cls, **kw: Any) -> RoverBuild:  # RoverBuild's other fields
        """Experiment 2: the front-left wheel removed, a skid at that corner."""
        return cls(wheels=WHEEL_NAMES[1:], **kw)

    @property
    def total_mass_kg(self) -> float:
        """Mass of the whole rover."""
        stubs = len(WHEEL_NAMES) - len(self.wheels)
        return self.chassis_mass_kg + self.mast_mass_kg + self.wheel_mass_kg * len(self.wheels) + 0.3 * stubs


def hub_in_base(name: str) -> tuple[float, float, float]:
    """Position of a wheel hub in the base frame."""
    x, y = WHEEL_XY_M[name]
    return (x, y + WHEEL_BASE_M / 2, -CHASSIS_ABOVE_HUB_M)


def _cross(a: tuple | list, b: list) -> np.ndarray:
    """a x b of two 3-vectors in floats (np.cross's own products and differences, without its overhead)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class Rover:
    """The rover multibody in one PyBullet client."""

    def __init__(self, client_id: int, build: RoverBuild, terrain: Terrain,
                 start_xy: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0, drop_m: float = 0.02) -> None:
        self.client_id = client_id
        self.build = build
        self.body_id, self.wheel_joints = self._create()
        self._place(terrain, start_xy, yaw, drop_m)

    def _create(self) -> tuple[int, dict[str, int]]:
        """Create the multibody; return its id and the joint index of each fitted wheel."""
        cid, b = self.client_id, self.build
        col = lambda **kw: p.createCollisionShape(physicsClientId=cid, **kw)  # noqa: E731
        chassis = col(shapeType=p.GEOM_BOX, halfExtents=CHASSIS_HALF_M)
        # (mass, collision shape, position, joint type, wheel name or "stub" or None for the mast)
        links: list[tuple[float, int, tuple[float, float, float], int, str | None]] = [
            (b.mast_mass_kg, -1, MAST_CENTRE_M, p.JOINT_FIXED, None)]
        for name in WHEEL_NAMES:
            if name in b.wheels:
                shape = col(shapeType=p.GEOM_SPHERE, radius=WHEEL_RADIUS_M)
                links.append((b.wheel_mass_kg, shape, hub_in_base(name), p.JOINT_REVOLUTE, name))
            else:
                shape = col(shapeType=p.GEOM_SPHERE, radius=WHEEL_RADIUS_M - b.stub_drop_m)
                links.append((0.3, shape, hub_in_base(name), p.JOINT_FIXED, "stub"))
        n = len(links)
        body = p.createMultiBody(
            baseMass=b.chassis_mass_kg, baseCollisionShapeIndex=chassis,
            linkMasses=[lk[0] for lk in links], linkCollisionShapeIndices=[lk[1] for lk in links],
            linkVisualShapeIndices=[-1] * n, linkPositions=[lk[2] for lk in links],
            linkOrientations=[[0, 0, 0, 1]] * n, linkInertialFramePositions=[[0, 0, 0]] * n,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * n, linkParentIndices=[0] * n,
            linkJointTypes=[lk[3] for lk in links], linkJointAxis=[[-1, 0, 0]] * n, physicsClientId=cid)
        joints = {name: i for i, (*_, kind, name) in enumerate(links) if kind == p.JOINT_REVOLUTE and name}
        for i, lk in enumerate(links):
            friction = b.wheel_friction if lk[4] in joints else b.stub_friction
            p.changeDynamics(body, i, lateralFriction=friction, rollingFriction=0.0, spinningFriction=0.001,
                             physicsClientId=cid)
        self._joint_list = [joints[w] for w in WHEEL_NAMES if w in joints]
        return body, joints

    def _place(self, terrain: Terrain, start_xy: tuple[float, float], yaw: float, drop_m: float) -> None:
        """Put the rover just above the terrain, rover origin over ``start_xy``, heading ``yaw``."""
        c, s = np.cos(yaw), np.sin(yaw)
        ground = {}
        ring = WHEEL_RADIUS_M * 0.6 * np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]])
        for name, (x, y) in WHEEL_XY_M.items():
            wx = start_xy[0] + c * (x + ring[:, 0]) - s * (y + ring[:, 1])
            wy = start_xy[1] + s * (x + ring[:, 0]) + c * (y + ring[:, 1])
            ground[name] = float(np.max(terrain.height_at(wx, wy)))
        front = (ground["FL"] + ground["FR"]) / 2
        rear = (ground["RL"] + ground["RR"]) / 2
        left = (ground["FL"] + ground["RL"]) / 2
        right = (ground["FR"] + ground["RR"]) / 2
        rot = attitude_matrix(np.arctan2(left - right, TREAD_M), np.arctan2(front - rear, WHEEL_BASE_M), yaw)
        lift = max(ground.values()) - front if max(ground.values()) > front + 0.05 else 0.0
        origin = np.array([start_xy[0], start_xy[1], front + drop_m + lift])
        base = origin - rot @ BASE_FROM_ROVER_M
        quat = Rotation.from_matrix(rot).as_quat()
        p.resetBasePositionAndOrientation(self.body_id, base.tolist(), quat.tolist(),
                                          physicsClientId=self.client_id)
        self.hold()

    def set_wheel_rates(self, rate_rad_s: float) -> None:
        """Drive every fitted wheel joint at ``rate_rad_s`` (positive: forward)."""
        n = len(self._joint_list)
        p.setJointMotorControlArray(self.body_id, self._joint_list, p.VELOCITY_CONTROL,
                                    targetVelocities=[rate_rad_s] * n,
                                    forces=[self.build.motor_torque_nm] * n, physicsClientId=self.client_id)

    def hold_wheel(self, name: str, torque_nm: float) -> None:
        """Hold one wheel's joint still with up to ``torque_nm`` (a stalled wheel, dragged by the others)."""
        p.setJointMotorControl2(self.body_id, self.wheel_joints[name], p.VELOCITY_CONTROL, targetVelocity=0.0,
                                force=torque_nm, physicsClientId=self.client_id)

    def hold(self) -> None:
        """Hold the wheels still (motors at zero rate)."""
        self.set_wheel_rates(0.0)

    def base_pose(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Raw base (chassis) pose: position and quaternion (x, y, z, w)."""
        return p.getBasePositionAndOrientation(self.body_id, physicsClientId=self.client_id)

    def world_from_rover(self) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation (3, 3) of the rover frame in the world, now."""
        pos, quat = self.base_pose()
        rot = matrix_from_quat(np.asarray(quat))
        return np.asarray(pos) + rot @ BASE_FROM_ROVER_M, rot

    def velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Linear velocity of the rover frame origin and angular velocity of the body (world)."""
        lin, ang = p.getBaseVelocity(self.body_id, physicsClientId=self.client_id)
        rot = matrix_one(self.base_pose()[1])
        return np.asarray(lin) + _cross(ang, (rot @ BASE_FROM_ROVER_M).tolist()), np.asarray(ang)

    def settle(self, max_s: float = 5.0, dt_s: float = 1 / 240, still_s: float = 0.3) -> float:
        """Step the physics with the wheels held until the rover is at rest; return the time taken."""
        self.hold()
        still, steps = 0, 0
        need = round(still_s / dt_s)
        while steps * dt_s < max_s and still < need:
            p.stepSimulation(physicsClientId=self.client_id)
            steps += 1
            lin, ang = p.getBaseVelocity(self.body_id, physicsClientId=self.client_id)
            still = still + 1 if np.linalg.norm(lin) < 2e-3 and np.linalg.norm(ang) < 5e-3 else 0
        return steps * dt_s
