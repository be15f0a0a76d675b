"""The HIL pacing loop: the world stepped at ``speed`` times wall time, the devices ticked in simulated time.

The loop is live from power-on: the simulated clock runs from the first pass, whatever the host does.
A motor that is never commanded holds its position (the world's drive stands at 0 m/s, the tilt motor
at its initial angle), so the rover stands still until its wheels are commanded. The wall clock and
sleep are injected (the scenario layer passes time.monotonic and time.sleep).

Per pass the loop steps every physics step the wall clock allows (at most ``max_steps_per_pass``) and
ticks the devices once, at the time of the last step: the device models are exact between ticks (the
LRF keeps its lines, the AMU samples the pose history at its own 20 ms times, the motor statuses are
measured at their own 20 ms times), so batching ticks changes no value, only the delivery delay (at most
one pass; the emulators count a frame that leaves a period late, firmware_sim/can/bus.py).

Given a ``gate`` (bench/hil/lockstep.py: the world waits for the onboard in virtual time), the loop asks it
before each step for a device time the world may not step into, ticks no device while it holds the
world at power-on, and ticks the devices at every status boundary it steps across (so a status goes
out before the world is one step past it, and a reply due to it can still act at the next tick).
"""

from __future__ import annotations

import math
import threading
from array import array
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from bench.hil.backends import BenchLrf
from bench.hil.lockstep import STATUS_PERIOD_S, ReplyGate
from estimator.validation import Validated, flag, integer, number

WallClock = Callable[[], float]
HELD_IDLE_S = 0.005
"""Wall seconds a gated loop sleeps while the world waits for the onboard (the host's cores are the
onboard's meanwhile: a 1 ms loop of device ticks would take them from the reply it waits for)."""


@dataclass(frozen=True)
class PaceConfig(Validated):
    """Speed factor (simulated s per wall s), loop idle period, the most steps per pass, line bookkeeping."""

    speed: float = number(1.0, 0.0, 1000.0, lo_open=True, doc="simulated seconds per wall second")
    idle_s: float = number(0.001, 0.0, 0.1, lo_open=True)
    max_steps_per_pass: int = integer(24, 1)
    record_lines: bool = flag(True)
    """Note the wall time each scan line was emitted (the latency benchmark); off for endless runs."""


class LineTimes:
    """Emission wall time of each scan line by its device time, 16 bytes a line (an hour's soak holds
    144,000 of them: a dict of floats would grow the bench by some 20 MB)."""

    def __init__(self) -> None:
        self._t = array("d")
        self._wall = array("d")

    def __setitem__(self, t_s: float, wall_s: float) -> None:
        if self._t and self._t[-1] == t_s:
            self._wall[-1] = wall_s
            return
        self._t.append(t_s)
        self._wall.append(wall_s)

    def __len__(self) -> int:
        return len(self._t)

    def items(self) -> list[tuple[float, float]]:
        """(device time, wall time) pairs, in the order noted."""
        return list(zip(self._t, self._wall, strict=True))


@dataclass
class PaceStats:
    """What the paced loop measured: steps, worst lag, line emission wall times, why it ended."""

    steps: int = 0
    passes: int = 0
    max_lag_s: float = 0.0
    wall_s: float = 0.0
    line_wall_s: LineTimes = field(default_factory=LineTimes)
    ended_by: str = ""
    """'done' (the stop predicate), 'sim_limit' (until_sim_s reached) or 'wall_timeout'."""


class PacedLoop:
    """Steps the world under ``lock`` at ``speed`` times wall time; ticks the devices once per pass.

    Commands arrive on the ports' threads and move the world's motors under the same lock.
    """

    def __init__(self, world: Any, lrf: BenchLrf, devices: Any, lock: threading.RLock, wall: WallClock,
                 sleep: Callable[[float], None], config: PaceConfig | None = None,
                 gate: ReplyGate | None = None) -> None:
        self.world, self.lrf, self.devices, self.lock = world, lrf, devices, lock
        self.wall, self.sleep = wall, sleep
        self.config = config or PaceConfig()
        self.gate = gate
        self._ticked_k = -(1 << 62)
        """The latest status boundary the devices were ticked at (gated loop)."""
        self.stats = PaceStats()
        self.on_step: list[Callable[[float], None]] = []
        """Called with the simulated time after each physics step (schedules of the world)."""

    def step_once(self) -> None:
        """One physics step, its scan lines routed to the LRF backend."""
        world = self.world
        with self.lock:
            world.step()
            for hook in self.on_step:
                hook(world.clock.t_s)
            samples = world.drain()
        self.stats.steps += 1
        if not samples:
            return
        n_lines = self.lrf.take(samples)
        if n_lines and self.config.record_lines:
            t_wall = self.wall()
            for line in self.lrf.newest(n_lines):
                self.stats.line_wall_s[round(line.t_s, 6)] = t_wall

    def run(self, done: Callable[[], bool], timeout_wall_s: float,
            until_sim_s: float = math.inf) -> PaceStats:
        """Step paced until done(), until_sim_s of simulated time, or timeout_wall_s of wall time.

        Returns the stats; ``stats.ended_by`` says which of the three ended it (never raises on time).
        """
        wall0, sim0 = self.wall(), self.world.clock.t_s
        dt = self.world.dt_s
        cfg, stats = self.config, self.stats
        while True:
            if done():
                stats.ended_by = "done"
                break
            now = self.wall()
            if now - wall0 > timeout_wall_s:
                stats.ended_by = "wall_timeout"
                break
            if self.world.clock.t_s >= until_sim_s - 0.5 * dt:
                stats.ended_by = "sim_limit"
                break
            target = min(sim0 + (now - wall0) * cfg.speed, until_sim_s)
            stats.max_lag_s = max(stats.max_lag_s, target - self.world.clock.t_s)
            steps = self._steps(target) if self.gate is None else self._gated_steps(target)
            if self.gate is None or steps:  # a held world's boundaries are ticked by _gated_steps
                self.devices.tick(self.world.clock.t_s)
            stats.passes += 1
            if steps == 0:
                self.sleep(cfg.idle_s if self.gate is None else HELD_IDLE_S)
        stats.wall_s += self.wall() - wall0
        return stats

    def _steps(self, target: float) -> int:
        """The steps the wall clock allows (at most max_steps_per_pass)."""
        steps, dt = 0, self.world.dt_s
        while self.world.clock.t_s < target - 0.5 * dt and steps < self.config.max_steps_per_pass:
            self.step_once()
            steps += 1
        return steps

    def _gated_steps(self, target: float) -> int:
        """The same, none into the gate's held time, and the devices ticked at each status boundary the
        world reaches (the first at power-on, before the first step)."""
        gate, world = self.gate, self.world
        assert gate is not None
        steps, dt = 0, world.dt_s
        while True:
            if gate.started:
                self._tick_boundary()  # a status due to be answered makes the gate hold
            hold = gate.hold_s()
            if hold is not None and world.clock.t_s + dt >= hold - 1e-9:
                break
            if not (world.clock.t_s < target - 0.5 * dt and steps < self.config.max_steps_per_pass):
                break
            self.step_once()
            steps += 1
        return steps

    def _tick_boundary(self) -> None:
        """Tick the devices once the world is at or past a status boundary not ticked yet."""
        k = _ticks(self.world.clock.t_s)
        if k > self._ticked_k:
            self._ticked_k = k
            self.devices.tick(self.world.clock.t_s)  # its status goes out now, before the next step


def _ticks(t_s: float) -> int:
    """Status boundaries passed by t_s (a boundary counts at its own time)."""
    return math.floor(t_s / STATUS_PERIOD_S + 1e-9)
