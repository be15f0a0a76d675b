"""The bench's device backends: firmware_sim's backend protocols implemented over the PyBullet world.

- LRF: the scan lines the LrfModel casts (routed here from the world's outbox by ``take``).
- AMU: the true attitude at the asked time (pose history, exact between physics steps) plus the
  attitude sensor's configured error (AttitudeErrorModel, one keyed draw per sample tick or per line).
- Tilt: CAN commands move the bench's TiltMotor (clamped to its limits); the status reads its angle.
- Wheels: CAN speed commands set the drive's commanded speed (mean of the fitted wheels); the
  encoders are the world's (they count the commanded rolling, whatever the slip).

Every method takes ``lock``: the HIL loop steps the world under the same lock, while commands
arrive on the ports' threads.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from bench.rotations import euler_from_matrix
from bench.rover.dims import WHEEL_NAMES
from bench.rover.drive import SlipProfile
from bench.rover.tilt_motor import TiltMotor
from bench.sensors.attitude import AttitudeErrorModel, AttitudeErrorModelConfig
from estimator.protocols.samples import AttitudeSample, ScanLine

if TYPE_CHECKING:
    from bench.world import World  # the world imports its sensors and devices


class BenchLrf:
    """LrfBackend over the LrfModel's lines."""

    def __init__(self, world: World, lock: threading.RLock, history: int = 64) -> None:
        self.world = world
        self.lock = lock
        self._lines: deque[ScanLine] = deque(maxlen=history)

    def take(self, samples: list) -> int:
        """Keep the ScanLines of a drained outbox; returns how many there were."""
        lines = [s for s in samples if isinstance(s, ScanLine)]
        if lines:
            with self.lock:
                self._lines.extend(lines)
        return len(lines)

    def newest(self, n: int) -> list[ScanLine]:
        """The n newest lines, oldest first."""
        with self.lock:
            return list(self._lines)[-n:] if n > 0 else []

    def now_s(self) -> float:
        """Simulated time."""
        with self.lock:
            return self.world.clock.t_s

    def latest_scan(self) -> ScanLine | None:
        """Newest complete line."""
        with self.lock:
            return self._lines[-1] if self._lines else None

    def scans_after(self, t_s: float) -> list[ScanLine]:
        """Complete lines newer than t_s, oldest first."""
        with self.lock:
            if not self._lines or self._lines[-1].t_s <= t_s:  # the common case: nothing new
                return []
            return [line for line in self._lines if line.t_s > t_s]


DRAWS_ORIGIN_LINES = 2
"""A HIL run's draws count from a line at a multiple of 0.1 s of device time: the LRF's 50 ms lines and
the AMU's 20 ms cycles (on its own clock, firmware_sim/periodic.py) meet there, as at a direct run's
start, so every line and every sample after it gets a direct run's draws."""


class BenchAmu:
    """AmuBackend: true attitude at t (pose history) with the configured sensor error."""

    def __init__(self, world: World, error: AttitudeErrorModelConfig, lock: threading.RLock,
                 rate_dt_s: float = 1.0 / 240.0) -> None:
        self.world = world
        self.lock = lock
        self.rate_dt_s = rate_dt_s
        self._error_config = error
        self._errors = AttitudeErrorModel(error, 0.0)

    def restart_errors(self, t0_s: float) -> None:
        """Count the sensor error's sample ticks and per-line slots from t0_s (the LRF's origin line, on
        its line grid: the draws of a line or a sample are then those of a direct run's)."""
        with self.lock:
            self._errors = AttitudeErrorModel(self._error_config, t0_s)

    def now_s(self) -> float:
        """Simulated time."""
        with self.lock:
            return self.world.clock.t_s

    def attitude_at(self, t_s: float) -> AttitudeSample:
        """What the sensor reports for t_s (Euler-angle rates by a backward difference)."""
        with self.lock:
            times = np.array([max(t_s - self.rate_dt_s, 0.0), t_s])
            _, rot = self.world.rover_pose_at(times)
            before, true = euler_from_matrix(rot)
            error = self._errors.error_rad(t_s)
        dt = times[1] - times[0]
        delta = true - before
        delta[2] = (delta[2] + math.pi) % (2 * math.pi) - math.pi
        rates = delta / dt if dt > 0 else np.zeros(3)
        measured = true + error
        measured[2] = (measured[2] + math.pi) % (2 * math.pi) - math.pi
        return AttitudeSample(float(t_s), *measured.tolist(), *rates.tolist())


class BenchTilt:
    """TiltBackend over the bench's TiltMotor."""

    def __init__(self, world: World, motor: TiltMotor, lock: threading.RLock) -> None:
        self.world = world
        self.motor = motor
        self.lock = lock
        self.commands = 0
        self.first_command_s: float | None = None
        """Simulated time of the first command (the onboard's plan has begun)."""
        self.on_first_command: Callable[[float], None] | None = None

    def command(self, target_deg: float, rate_deg_s: float) -> None:
        """Move towards target_deg at rate_deg_s, both clamped to the motor's limits."""
        self.command_at(None, target_deg, rate_deg_s)

    def command_at(self, t_s: float | None, target_deg: float, rate_deg_s: float) -> None:
        """The same from simulated time t_s (None or a time passed: now), the driver's control tick."""
        cfg = self.motor.config
        target = min(max(float(target_deg), cfg.min_deg), cfg.max_deg)
        rate = min(abs(float(rate_deg_s)), cfg.rate_deg_s) or cfg.rate_deg_s
        with self.lock:
            now = self.world.clock.t_s
            t_eff = now if t_s is None else max(float(t_s), now)
            self.motor.command_at(t_eff, target, rate)
            self.commands += 1
            if self.first_command_s is None:
                self.first_command_s = t_eff
                if self.on_first_command is not None:
                    self.on_first_command(self.first_command_s)

    def angle_deg(self) -> float:
        """True tilt angle now."""
        with self.lock:
            return float(self.motor.tilt_at(self.world.clock.t_s))

    def angle_deg_at(self, t_s: float) -> float:
        """True tilt angle at a recent time (the driver's status, measured at its own device time)."""
        with self.lock:
            return float(self.motor.tilt_at(min(t_s, self.world.clock.t_s)))


class BenchWheels:
    """WheelBackend: commanded rim speeds drive the world's rover; encoders from the world."""

    def __init__(self, world: World, lock: threading.RLock,
                 on_drive: Callable[[float], None] | None = None) -> None:
        self.world = world
        self.lock = lock
        self.fitted = tuple(name in world.config.build.wheels for name in WHEEL_NAMES)
        self._speed = [0.0] * len(WHEEL_NAMES)
        self._on_drive = on_drive
        self.drive_start_s: float | None = None
        """Simulated time of the first command that set the rover moving (None: it has stood so far)."""

    def set_speed(self, wheel: int, m_s: float) -> None:
        """Commanded rim speed of one wheel; the drive follows the mean of the fitted wheels."""
        self.set_speed_at(wheel, None, m_s)

    def set_speed_at(self, wheel: int, t_s: float | None, m_s: float) -> None:
        """The same from the driver's control tick t_s (None: now). The drive takes its speed at its own
        20 ms servo ticks (bench/world.py), so a speed set before the tick at t_s acts from t_s; t_s is the
        drive's start time when it sets the rover moving."""
        with self.lock:
            now = self.world.clock.t_s
            self._speed[wheel] = float(m_s)
            speeds = [v for v, fitted in zip(self._speed, self.fitted, strict=True) if fitted]
            self.world.drive.speed_m_s = min(max(sum(speeds) / len(speeds), 0.0), 0.2)
            if self.drive_start_s is None and self.world.drive.speed_m_s > 0:
                self.drive_start_s = now if t_s is None else max(float(t_s), now)
                if self._on_drive is not None:
                    self._on_drive(self.drive_start_s)

    def encoder_counts(self, wheel: int) -> int:
        """Encoder counter of one wheel (0 for a wheel that is not fitted)."""
        return self.encoder_counts_at(wheel, math.inf)

    def encoder_counts_at(self, wheel: int, t_s: float) -> int:
        """Encoder counter of one wheel at a recent time, no later than now (the driver's status time)."""
        with self.lock:
            count = self.world.encoders.counts_at(min(t_s, self.world.clock.t_s))[wheel]
        return 0 if count is None else int(count)


class MovingSchedule:
    """The scenario's moving-phase schedules (slip profile, scripted push), started when the wheels are.

    In HIL the onboard decides when the rover drives, so the slip profile (scenario times relative to
    the moving start) and the disturbance are held back until the first drive command and then
    shifted to its time; until then the slip stays at the profile's first value and nothing pushes.
    """

    def __init__(self, world: World, planned_start_s: float) -> None:
        self.world = world
        self.planned_start_s = float(planned_start_s)
        self._slip = world.drive.slip
        self._disturbance = world.config.disturbance
        world.config = dataclasses.replace(world.config, disturbance=None)
        self.started_s: float | None = None

    def start(self, t_s: float) -> None:
        """The wheels were first commanded at simulated time t_s: shift the schedules there."""
        shift = float(t_s) - self.planned_start_s
        self.started_s = float(t_s)
        self.world.drive.slip = SlipProfile(tuple((t + shift, s) for t, s in self._slip.points))
        if self._disturbance is not None:
            moved = dataclasses.replace(self._disturbance, start_s=self._disturbance.start_s + shift)
            self.world.config = dataclasses.replace(self.world.config, disturbance=moved)
