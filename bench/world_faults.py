"""World faults of a run's fault plan (firmware_sim.fault_plan), as the world applies them each step.

- ``world.wheel_stall``: the wheel's joint is held (its motor at zero rate with a holding torque; the
  other wheels drag it along) and its encoder does not advance for ``duration_s``.
- ``world.soft_soil``: where a wheel's contact point lies between ``span_m`` along the world's y axis
  (the rover's heading at its start, docs/conventions.md: a patch the drive enters, its edges across the
  path; the front wheels enter it first, the rear ones a wheel base later), that wheel loses ``slip`` of
  its rolling; the rover's body advances by the mean of its fitted wheels'
  (1 - slip), composed with the scenario's slip profile: 1 - s = (1 - s_profile) (1 - s_soil). The
  truth's ``slip_profile`` is that composed slip (the one the judge compares the onboard against),
  ``slip_soil`` the soil's part.
- ``world.rock_impact``: a short imposed rotation, not a physics impulse: roll and pitch each rise by
  ``spike_deg`` along a half sine of IMPACT_S about the rover frame's origin (the ground point between
  the front wheels), in the pose every sensor and the truth read (the physics body is not moved). A
  real impulse on a 40 kg rover standing on four wheels does not give a chosen peak angle: the peak
  would depend on the contact solver, and the wheels' penetration after it would be the solver's too.
  The truth records the rotation imposed (``impact_deg``) and the attitude with it.

The plan's times are simulated seconds (the world's clock). The world ticks the plan (begin and end
edges are logged at their simulated time, whoever else ticks it too).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from bench.rotations import attitude_from_matrix, attitude_matrix, matrix_from_quat
from bench.rover.build import BASE_FROM_ROVER_M
from bench.rover.dims import WHEEL_NAMES, WHEEL_XY_M
from estimator.errors import ConfigError

if TYPE_CHECKING:
    from bench.world import World


class ScheduledFault(Protocol):
    """A placed fault as the world reads it (firmware_sim.fault_plan.ScheduledFault)."""

    event: Any
    index: int
    begin_s: float
    end_s: float


class FaultPlan(Protocol):
    """What the world asks of a run's fault plan (firmware_sim.fault_plan.FaultPlan; the bench does not
    import the emulators' package, whose validation comes from the estimator)."""

    pending: list[Any]
    faults: list[Any]

    def tick(self, now_s: float) -> None: ...

    def active(self, target: str, kinds: Sequence[str], t_s: float) -> list[Any]: ...

    def onsets(self, consumer: str, target: str, kind: str, now_s: float) -> list[Any]: ...

    def count(self, fault: Any, effect: str, n: int = 1) -> None: ...

TARGET = "world"
CONSUMER = "world"
"""The name the world asks the plan's one-shot onsets under."""
IMPACT_S = 0.1
"""Length of a rock impact's attitude spike (a half sine, its peak at half of it)."""
HOLD_TORQUE_FACTOR = 10.0
"""A stalled wheel's joint is held with this many times the drive motor's torque (a locked gearbox)."""
WHEEL_ALIASES = {"front_left": "FL", "front_right": "FR", "rear_left": "RL", "rear_right": "RR"}
"""Long wheel names a fault may use for the motors' (WHEEL_NAMES)."""


def wheel_code(name: str) -> str:
    """The motors' name of a wheel ('FL'...) from either spelling (ConfigError for an unknown one)."""
    code = WHEEL_ALIASES.get(name.lower(), name.upper())
    if code not in WHEEL_NAMES:
        raise ConfigError(f"wheel {name!r} is not a wheel; allowed: {', '.join(WHEEL_NAMES)} or "
                          f"{', '.join(WHEEL_ALIASES)}")
    return code


class WorldFaults:
    """The world's view of a fault plan: which wheels are stalled, the soil's slip, the impacts."""

    def __init__(self, plan: FaultPlan, fitted: tuple[str, ...]) -> None:
        self.plan = plan
        self.fitted = fitted
        events = [*plan.pending, *(f.event for f in plan.faults)]
        for ev in events:
            if ev.target == TARGET and ev.kind == "wheel_stall" and wheel_code(ev.wheel or "") not in fitted:
                raise ConfigError(f"world.wheel_stall: wheel {ev.wheel!r} is not fitted; fitted: "
                                  f"{', '.join(fitted)}")
        self.stalled: dict[int, str] = {}
        """Fault index -> wheel of the stalls the world applies now."""
        self.impacts: list[ScheduledFault] = []
        self._contacts = np.array([WHEEL_XY_M[w] for w in fitted], dtype=float).T
        """The fitted wheels' contact points in the rover frame (x and y rows; z = 0)."""

    def stalls_at(self, t_s: float) -> dict[int, ScheduledFault]:
        """The wheel_stall faults acting at t_s, by fault index."""
        return {f.index: f for f in self.plan.active(TARGET, ("wheel_stall",), t_s)}

    def after_physics(self, world: World, t_prev_s: float, t_now_s: float) -> None:
        """Tick the plan; start and end stalls crossed by this step (joints and encoders), note impacts."""
        self.plan.tick(t_now_s)
        now = self.stalls_at(t_now_s)
        for index in [i for i in self.stalled if i not in now]:
            self._release(world, self.plan.faults[index])
        for index, fault in now.items():
            if index not in self.stalled:
                self._hold(world, fault, max(fault.begin_s, t_prev_s))
        for fault in self.plan.onsets(CONSUMER, TARGET, "rock_impact", t_now_s):
            self.impacts.append(fault)
            self.plan.count(fault, "impacts")

    def _hold(self, world: World, fault: ScheduledFault, t_s: float) -> None:
        wheel = wheel_code(fault.event.wheel or "")
        self.stalled[fault.index] = wheel
        world.encoders.hold(WHEEL_NAMES.index(wheel), t_s)
        self.apply_joints(world)
        self.plan.count(fault, "wheels_stalled")

    def _release(self, world: World, fault: ScheduledFault) -> None:
        wheel = self.stalled.pop(fault.index)
        i = WHEEL_NAMES.index(wheel)
        world.encoders.release(i, min(fault.end_s, world.clock.t_s))
        held = world.encoders.shaft_counts(fault.end_s) - world.encoders.shaft_counts(fault.begin_s)
        self.plan.count(fault, "encoder_counts_held", max(int(held), 0))
        self.apply_joints(world)

    def apply_joints(self, world: World) -> None:
        """Drive the free wheels at the drive's rate and hold the stalled ones."""
        world.rover.set_wheel_rates(world.wheel_rate_rad_s)
        for wheel in set(self.stalled.values()):
            world.rover.hold_wheel(wheel, HOLD_TORQUE_FACTOR * world.config.build.motor_torque_nm)

    def soil_slip(self, t_s: float, pos: np.ndarray, rot: np.ndarray) -> float:
        """The soil's slip of the body at t_s: the mean over the fitted wheels of each one's soil slip."""
        patches = self.plan.active(TARGET, ("soft_soil",), t_s)
        if not patches:
            return 0.0
        ys = (pos[1] + rot[1, :2] @ self._contacts).tolist()  # each fitted wheel's contact point's y
        slips = [0.0] * len(ys)
        for fault in patches:
            inside = [_within(y, fault.event.span_m) for y in ys]
            if any(inside):
                self.plan.count(fault, "truth_ticks_in_soil")
            slip = fault.event.slip or 0.0
            slips = [max(s, slip) if hit else s for s, hit in zip(slips, inside, strict=True)]
        return sum(slips) / len(slips)

    def impact_deg(self, t_s: float) -> float:
        """The imposed attitude spike at t_s (degrees, added to roll and to pitch)."""
        total = 0.0
        for fault in self.impacts:
            u = (t_s - fault.begin_s) / IMPACT_S
            if 0.0 <= u <= 1.0:
                total += (fault.event.spike_deg or 0.0) * math.sin(math.pi * u)
        return total

    def spiked_pose(self, t_s: float, pos: tuple, quat: tuple) -> tuple[tuple, tuple]:
        """The base pose with the impact's rotation at t_s, about the rover frame's origin."""
        spike = math.radians(self.impact_deg(t_s))
        if spike == 0.0:
            return pos, quat
        rot = matrix_from_quat(np.asarray(quat))
        origin = np.asarray(pos) + rot @ BASE_FROM_ROVER_M
        roll, pitch, yaw = (float(a) for a in attitude_from_matrix(rot))
        new_rot = attitude_matrix(roll + spike, pitch + spike, yaw)
        base = origin - new_rot @ BASE_FROM_ROVER_M
        return tuple(base.tolist()), tuple(Rotation.from_matrix(new_rot).as_quat().tolist())


def _within(y: float, span: tuple[float, float] | None) -> bool:
    """y lies between the span's two ends (in either order)."""
    return span is not None and min(span) <= y <= max(span)
