"""Direct mode's devices: the onboard app's LRF and CAN driver interface served in-process, no ports.

``OnboardApp`` (estimator.onboard.app) reads an LRF driver (start_stream, poll, stop) and the CAN
devices (start_amu, poll, command_tilt, command_wheels, stop_amu). In HIL mode those are the real
drivers on the emulators' ports. Here the samples are the world's own decoded samples (the LRF
model's lines, the attitude sensor, the tilt motor and the wheel encoders, in time order), and the
commands go to the same tilt and wheel backends (bench.hil.backends) that the HIL motor emulators
drive, so the plan is played by the onboard controller in both modes. A command acts as the HIL motor
drivers apply one (firmware_sim/can/motors.py): at the control tick after the latest motor status
delivered (the tilt sample the controller answered), one status period on. The attitude and tilt
samples go through their devices' codecs first (scenarios.runners.wire.py), as in HIL mode.
"""

from __future__ import annotations

import threading

from bench.hil.backends import BenchTilt, BenchWheels, MovingSchedule
from bench.rover.dims import WHEEL_NAMES
from estimator.errors import ConfigError
from estimator.protocols.samples import LRF_FIRST_STEP, LRF_LAST_STEP, AttitudeSample, ScanLine, TiltSample
from firmware_sim.can.motors import PERIOD_S
from scenarios.runners.setup_world import Bench
from scenarios.runners.wire import wire_sample, wire_tilt_command, wire_wheel_speed_m_s


class InProcessLrf:
    """The LRF driver interface over the world's scan lines (delivered while the stream is on)."""

    def __init__(self) -> None:
        self.streaming = False
        self._lines: list[ScanLine] = []
        self.stats = {"lines": 0, "lines_while_stopped": 0}

    def start_stream(self, start_step: int, end_step: int, cluster: int) -> None:
        """Stream whole lines (the LRF model casts every step: only the full range is served)."""
        if (start_step, cluster) != (LRF_FIRST_STEP, 1) or end_step < LRF_LAST_STEP:
            raise ConfigError(f"in-process LRF: start_step/end_step/cluster=({start_step}, {end_step}, "
                              f"{cluster}): allowed only the full line ({LRF_FIRST_STEP}, {LRF_LAST_STEP}, "
                              "1) in direct mode")
        self.streaming = True

    def stop(self) -> None:
        """Stop the stream."""
        self.streaming = False

    def feed(self, line: ScanLine) -> None:
        """One line cast by the world."""
        if self.streaming:
            self._lines.append(wire_sample(line))
            self.stats["lines"] += 1
        else:
            self.stats["lines_while_stopped"] += 1

    def poll(self) -> list[ScanLine]:
        """Lines since the last poll."""
        out, self._lines = self._lines, []
        return out


class InProcessCan:
    """The CAN devices interface: world samples in; tilt and wheel commands out to the bench's backends."""

    def __init__(self, tilt: BenchTilt, wheels: BenchWheels, fitted: tuple[str, ...]) -> None:
        unknown = [w for w in fitted if w not in WHEEL_NAMES]
        if unknown:
            raise ConfigError(f"in-process CAN: wheels {unknown} unknown; allowed {', '.join(WHEEL_NAMES)}")
        self.tilt, self.wheels = tilt, wheels
        self.fitted = tuple(WHEEL_NAMES.index(w) for w in fitted)
        self.amu_on = False
        self._samples: list = []
        self.last_status_s: float | None = None
        """Device time of the latest tilt sample polled (the motor status a command answers)."""
        self.stats = {"samples": 0, "tilt_commands": 0, "wheel_commands": 0}

    def start_amu(self) -> None:
        """Attitude samples are delivered from now on."""
        self.amu_on = True

    def stop_amu(self) -> None:
        """Attitude samples are no longer delivered."""
        self.amu_on = False

    def command_tilt(self, target_deg: float, rate_deg_s: float) -> None:
        """Move the bench's tilt motor (clamped to its limits, as its driver does) from the next tick."""
        self.tilt.command_at(self.effect_s(), *wire_tilt_command(target_deg, rate_deg_s))
        self.stats["tilt_commands"] += 1

    def command_wheels(self, speed_m_s: float) -> None:
        """Every fitted wheel at rim speed ``speed_m_s``."""
        t_s, speed_m_s = self.effect_s(), wire_wheel_speed_m_s(speed_m_s)
        for wheel in self.fitted:
            self.wheels.set_speed_at(wheel, t_s, speed_m_s)
        self.stats["wheel_commands"] += 1

    def effect_s(self) -> float | None:
        """When a command sent now acts: the control tick after the latest status polled (None: at once)."""
        return None if self.last_status_s is None else self.last_status_s + PERIOD_S

    def feed(self, sample: object) -> None:
        """One attitude, tilt or wheel sample of the world."""
        if self.amu_on or not isinstance(sample, AttitudeSample):
            self._samples.append(wire_sample(sample))
            self.stats["samples"] += 1

    def poll(self, timeout_s: float = 0.0) -> list:
        """Samples since the last poll (never waits: the world has stepped before)."""
        out, self._samples = self._samples, []
        for sample in out:
            if isinstance(sample, TiltSample):
                self.last_status_s = sample.t_s
        return out


class InProcessDevices:
    """The LRF and CAN devices of a bench, fed from the world's outbox after each step."""

    def __init__(self, bench: Bench) -> None:
        world = bench.world
        lock = threading.RLock()
        self.tilt = BenchTilt(world, bench.tilt, lock)
        self.lrf = InProcessLrf()
        self.moving = MovingSchedule(world, bench.timeline.move_start_s)
        """The slip profile and the push start with the wheels' first drive, as in HIL mode."""
        self.can = InProcessCan(self.tilt, BenchWheels(world, lock, on_drive=self.moving.start),
                                self.wheels(bench))
        self.world = world

    @staticmethod
    def wheels(bench: Bench) -> tuple[str, ...]:
        """The fitted wheels, in the project's order."""
        return tuple(w for w in WHEEL_NAMES if w in bench.world.config.build.wheels)

    def route(self, samples: list) -> None:
        """Give each drained sample to its device."""
        for sample in samples:
            if isinstance(sample, ScanLine):
                self.lrf.feed(sample)
            else:
                self.can.feed(sample)
