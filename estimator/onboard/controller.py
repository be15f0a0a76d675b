"""The tilt-motor controller and drive plan: a state machine driven by the tilt samples' device time.

Phases: ``to_start`` (tilt to start_deg), ``reference`` (standing sweep start -> end), ``return`` (tilt
back to start_deg), ``moving`` (wheels driven, sweep start -> end, hold at start_deg, or nod: back
to the other end each time the tilt arrives at one; ``set_nod`` moves those ends, a tilt schedule's
choice: estimator/onboard/tilt_schedule.py), ``done``. Arrivals at the end of the reference
sweep and back at the start are held for settle_s; the moving phase lasts moving_s of device time
(a sweep stays at end_deg once it gets there).
Each phase's interval of device time is recorded, so a scan line is given to the phase that
contains its rotation, once the tilt samples have reached past it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from estimator.onboard.config import PlanConfig
from estimator.protocols.samples import LRF_ROTATION_S, TiltSample

SWEEPS = ("reference", "moving")
"""Phases whose scan lines are processed."""


@dataclass(frozen=True)
class TiltMove:
    """Command: turn the LRF to target_deg at rate_deg_s."""

    target_deg: float
    rate_deg_s: float


@dataclass(frozen=True)
class Drive:
    """Command: every wheel at speed_m_s."""

    speed_m_s: float


Command = TiltMove | Drive


class SweepController:
    """Decides the tilt and wheel commands from the measured tilt angle; records phase intervals."""

    def __init__(self, plan: PlanConfig) -> None:
        self.plan = plan
        self.phase = "idle"
        self.intervals: dict[str, list[float]] = {}
        self.t_known_s = -math.inf
        self._t_start: float | None = None
        self._arrived_s: float | None = None
        self._nod_target = plan.end_deg
        self._nod: tuple[float, float] = (plan.start_deg, plan.end_deg)
        """The moving nod's (start_deg, end_deg): the plan's unless ``set_nod`` changed it."""
        self._angle_deg = math.nan
        self._moving_used_s = 0.0
        self.references = 0
        self._unplaced: TiltMove | None = None
        self._last_move: tuple[TiltMove, float, float] | None = None
        """The last tilt command with the device time and the angle it was sent at (for its retry)."""
        self._sent_pending = False
        """True until the poll after the last tilt command gives it its device time (``polled``)."""
        self.tilt_retries = 0
        """Tilt commands sent again because the tilt did not move (a frame lost on the bus)."""
        """New reference sweeps taken on command."""
        self._speed = 0.0

    @property
    def done(self) -> bool:
        """True when the plan has ended."""
        return self.phase == "done"

    def start(self) -> list[Command]:
        """The first commands: wheels stopped, tilt to the start angle."""
        self.phase = "to_start"
        first = self.plan.reference_start_deg if self.plan.reference else self.plan.start_deg
        return self._outside([Drive(0.0), TiltMove(first, self.plan.return_rate_deg_s)])

    def _outside(self, cmds: list[Command]) -> list[Command]:
        """Commands sent outside a tilt sample (start, new reference): their tilt command is the one to
        retry, from the next sample's time and angle."""
        self._last_move = None
        self._unplaced = next((c for c in reversed(cmds) if isinstance(c, TiltMove)), None)
        return cmds

    def stop(self) -> list[Command]:
        """Commands that leave the rover safe (wheels stopped); ends the plan."""
        self._close(self.t_known_s)
        self.phase = "done"
        return [Drive(0.0)]

    def _open(self, name: str, t_s: float) -> None:
        self.phase = name
        self.intervals[name] = [t_s, math.inf]

    def _close(self, t_s: float) -> None:
        interval = self.intervals.get(self.phase)
        if interval is not None and interval[1] == math.inf:
            interval[1] = t_s

    def _at(self, angle_deg: float, target_deg: float) -> bool:
        return abs(angle_deg - target_deg) <= self.plan.tolerance_deg

    def on_tilt(self, sample: TiltSample) -> list[Command]:
        """Advance the plan with one tilt sample; returns the commands to send now."""
        t, angle = sample.t_s, math.degrees(sample.tilt_rad)
        self.t_known_s = max(self.t_known_s, t)
        self._angle_deg = angle
        if self._t_start is None:
            self._t_start = t
        if self.phase not in ("idle", "done") and t - self._t_start > self.plan.max_plan_s:
            return self.stop()
        if self._unplaced is not None:
            self._last_move, self._unplaced = (self._unplaced, t, angle), None
        handler = getattr(self, f"_on_{self.phase}", None)
        cmds: list[Command] = handler(t, angle) if handler else []
        moves = [c for c in cmds if isinstance(c, TiltMove)]
        if moves:
            self._last_move, self._sent_pending = (moves[-1], t, angle), True
        elif self.phase != "done":
            cmds += self._retry(t, angle)
        return cmds

    def _retry(self, t: float, angle: float) -> list[Command]:
        """The last tilt command again when the tilt has stood short of its target for command_retry_s
        since it was sent (a command lost on the bus; a real driver may also miss one)."""
        if self._last_move is None:
            return []
        move, sent_s, sent_angle = self._last_move
        if self._at(angle, move.target_deg) or abs(angle - sent_angle) > self.plan.tolerance_deg:
            return []
        if t - sent_s < self.plan.command_retry_s - 1e-9:
            return []
        self._last_move, self._sent_pending = (move, t, angle), True
        self.tilt_retries += 1
        return [move]

    def polled(self, newest_s: float) -> None:
        """A poll whose newest motor status is at ``newest_s`` (device time), before its samples are handled:
        the tilt command sent before it went out at that time, not at the status it was sent on. An onboard
        behind its stream (a backlog in the port) then handles statuses measured before its command reached
        the driver, which stand for good reason and are no cause to send it again."""
        if self._sent_pending and self._last_move is not None:
            move, sent_s, angle = self._last_move
            self._last_move, self._sent_pending = (move, max(sent_s, newest_s), angle), False

    def _begin_sweep(self, name: str, t: float) -> list[Command]:
        self._close(t)
        self._open(name, t)
        if name == "reference":
            return [TiltMove(self.plan.reference_end_deg, self.plan.return_rate_deg_s)]
        self._speed = self._plan_speed(self._moving_used_s)  # a stand from the start keeps the wheels still
        cmds: list[Command] = [Drive(self._speed)]
        if self.plan.moving == "hold":
            return cmds
        self._nod_target = self.plan.end_deg  # from start_deg, also after a new reference taken mid-nod
        self._nod = (self.plan.start_deg, self.plan.end_deg)
        return [*cmds, TiltMove(self.plan.end_deg, self.plan.rate_deg_s)]

    def _on_to_start(self, t: float, angle: float) -> list[Command]:
        first = self.plan.reference_start_deg if self.plan.reference else self.plan.start_deg
        if not self._at(angle, first):
            return []
        return self._begin_sweep("reference" if self.plan.reference else "moving", t)

    def _settled(self, t: float, arrived: bool) -> bool:
        """True once the target has been held for settle_s of device time."""
        if not arrived:
            self._arrived_s = None
            return False
        if self._arrived_s is None:
            self._arrived_s = t
        return t - self._arrived_s >= self.plan.settle_s - 1e-9

    def _on_reference(self, t: float, angle: float) -> list[Command]:
        if not self._settled(t, self._at(angle, self.plan.reference_end_deg)):
            return []
        self._arrived_s = None
        self._close(t)
        self._open("return", t)
        return [TiltMove(self.plan.start_deg, self.plan.return_rate_deg_s)]

    def _on_return(self, t: float, angle: float) -> list[Command]:
        if not self._settled(t, self._at(angle, self.plan.start_deg)):
            return []
        self._arrived_s = None
        return self._begin_sweep("moving", t)

    def new_reference(self) -> list[Command]:
        """On command while moving: wheels stopped, a new standing reference sweep, then the rest of
        the moving time (the intervals then hold the latest reference and moving sweeps); [] if the
        plan is not moving or has no reference sweep."""
        if self.phase != "moving" or not self.plan.reference:
            return []
        self._moving_used_s += self.t_known_s - self.intervals["moving"][0]
        self._close(self.t_known_s)
        self.phase = "to_start"
        self._arrived_s = None
        self.references += 1
        move = TiltMove(self.plan.reference_start_deg, self.plan.return_rate_deg_s)
        return self._outside([Drive(0.0), move])

    def _on_moving(self, t: float, angle: float) -> list[Command]:
        rel = t - self.intervals["moving"][0] + self._moving_used_s
        if rel >= self.plan.moving_s - 1e-9:
            return self.stop()
        cmds: list[Command] = self._drive_at(rel)
        if self.plan.moving == "nod" and self._at(angle, self._nod_target):
            start, end = self._nod
            self._nod_target = start if self._nod_target == end else end
            cmds.append(TiltMove(self._nod_target, self.plan.rate_deg_s))
        return cmds

    def set_nod(self, start_deg: float, end_deg: float) -> list[Command]:
        """The moving nod between these ends from now on: the tilt sent at once to the end farther from its
        angle (the next pass a whole one), then back and forth; [] (nothing changed) outside a moving nod."""
        if self.phase != "moving" or self.plan.moving != "nod":
            return []
        self._nod = (start_deg, end_deg)
        angle = self._angle_deg
        self._nod_target = start_deg if abs(angle - start_deg) > abs(angle - end_deg) else end_deg
        move = TiltMove(self._nod_target, self.plan.rate_deg_s)
        self._last_move, self._sent_pending = (move, self.t_known_s, angle), True
        return [move]

    def _plan_speed(self, rel_s: float) -> float:
        """The plan's wheel speed at rel_s into the moving time: 0 during its stands."""
        return 0.0 if any(a <= rel_s < b for a, b in self.plan.stops) else self.plan.speed_m_s

    def _drive_at(self, rel_s: float) -> list[Command]:
        """A Drive command when the plan's stands start or end the wheels (nothing otherwise)."""
        speed = self._plan_speed(rel_s)
        if speed == self._speed:
            return []
        self._speed = speed
        return [Drive(speed)]

    def phase_of_line(self, t_line_s: float) -> str | None:
        """The phase whose interval holds the whole rotation starting at t_line_s (None: none yet/none)."""
        t_end = t_line_s + LRF_ROTATION_S
        for name, (t0, t1) in self.intervals.items():
            if t0 <= t_line_s and t_end <= t1:
                return name
        return None

    def decided(self, t_line_s: float) -> bool:
        """True when the tilt samples reach past the line, so its phase is final."""
        return self.done or self.t_known_s >= t_line_s + LRF_ROTATION_S
