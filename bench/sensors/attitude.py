"""Attitude sensor model (AMU): true roll/pitch/yaw of the rover plus configured errors, at 50 Hz.

Angles follow docs/conventions.md: world_from_rover = Rz(yaw) @ Rx(pitch) @ Ry(roll); roll about Y
(right side down), pitch about X (nose up), yaw about Z (turn left). The random error of Table 3 is
a bounded uniform draw of +-bound_deg per sample (or held for per_line_s, one draw per scan line).
Every draw is keyed (bench/draws.py): a function of the seed and of the sample's tick (or the line's
slot) counted from the model's origin, never of the order or the number of the calls.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.draws import STREAM_ATTITUDE_NOISE, STREAM_ATTITUDE_UNIFORM, keyed_rng
from bench.rotations import attitude_one
from estimator.protocols.samples import AttitudeSample
from estimator.validation import Problem, Validated, choice, instance, integer, number

if TYPE_CHECKING:
    from bench.world import World  # the world imports its sensors and devices

ERROR_MODES = ("none", "uniform")
"""Random error models by name: none, or Table 3's bounded uniform draw."""
ERROR_AXES = {"pitch": (False, True, False), "roll": (True, False, False), "both": (True, True, False),
              "all": (True, True, True)}
"""Axes (roll, pitch, yaw) that the random error and the noise act on, by name."""
_EPS_S = 1e-9
_DEG = math.pi / 180.0


@dataclass(frozen=True)
class AttitudeErrorModelConfig(Validated):
    """Error of the attitude sensor: random mode and bound, axes, bias per axis, Gaussian noise, seed."""

    mode: str = choice("none", ERROR_MODES, doc="random error: none, or Table 3's bounded uniform draw")
    bound_deg: float = number(0.0, 0.0, None, doc="bound of the uniform draw (0 with mode 'none')")
    axes: str = choice("both", tuple(ERROR_AXES), doc="axes the random error and the noise act on")
    bias_roll_deg: float = number(0.0)
    bias_pitch_deg: float = number(0.0)
    bias_yaw_deg: float = number(0.0)
    noise_sigma_deg: float = number(0.0, 0.0, None)
    per_line_s: float | None = number(None, 0.0, None, lo_open=True, optional=True,
                                      doc="hold each draw this long (one per scan line); None: per sample")
    seed: int = integer(0)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """A uniform draw needs a bound, and no random error means no bound."""
        mode, bound = values["mode"], values["bound_deg"]
        if mode == "uniform" and bound <= 0:
            return [("bound_deg", f"{bound!r} is out of range; allowed 0 < value with mode 'uniform'")]
        if mode == "none" and bound != 0:
            return [("bound_deg", f"{bound!r} is not allowed; allowed: 0 with mode 'none'")]
        return []

    @property
    def bias_rad(self) -> np.ndarray:
        """Bias (roll, pitch, yaw) in rad."""
        return np.deg2rad([self.bias_roll_deg, self.bias_pitch_deg, self.bias_yaw_deg])

    @property
    def axes_mask(self) -> np.ndarray:
        """1.0 on the axes (roll, pitch, yaw) the random error and noise act on, else 0.0."""
        return np.array(ERROR_AXES[self.axes], dtype=float)


class AttitudeErrorModel:
    """Seeded error source: error(t) in rad (roll, pitch, yaw), a pure function of t.

    A sample's draws are those of its tick, the nearest multiple of ``sample_s`` after ``t0_s``; with
    ``per_line_s`` the uniform draw is that of the slot [t0 + k per_line_s, t0 + (k+1) per_line_s)
    holding t (``t0_s`` on the LRF's line grid: one draw per scan line).
    """

    def __init__(self, config: AttitudeErrorModelConfig, t0_s: float = 0.0, sample_s: float = 0.02) -> None:
        self.config = config
        self._t0_s = t0_s
        self._sample_s = sample_s
        self._held_index: int | None = None
        self._held = [0.0, 0.0, 0.0]
        self._mask, self._bias_rad = config.axes_mask.tolist(), config.bias_rad.tolist()  # built once

    def tick(self, t_s: float) -> int:
        """The sample tick of t_s: the nearest multiple of sample_s after the origin (negative before)."""
        return math.floor((t_s - self._t0_s) / self._sample_s + 0.5)

    def slot(self, t_s: float) -> int:
        """The per-line slot holding t_s (per_line_s set), counted from the origin."""
        per_line_s = self.config.per_line_s or self._sample_s
        return math.floor((t_s - self._t0_s) / per_line_s + _EPS_S)

    def _uniform(self, t_s: float) -> list[float]:
        cfg = self.config
        index = self.tick(t_s) if cfg.per_line_s is None else self.slot(t_s)
        if index != self._held_index:
            self._held_index = index
            self._held = keyed_rng(cfg.seed, STREAM_ATTITUDE_UNIFORM, index).uniform(
                -cfg.bound_deg, cfg.bound_deg, 3).tolist()
        return self._held

    def error_rad(self, t_s: float) -> np.ndarray:
        """Error (roll, pitch, yaw) in rad of the sample at t_s."""
        return np.array(self.error_one(t_s))

    def error_one(self, t_s: float) -> list[float]:
        """error_rad as floats, the same values bit for bit (numpy's deg2rad is x * (pi / 180))."""
        cfg = self.config
        random_deg = [0.0, 0.0, 0.0]
        if cfg.mode == "uniform":
            random_deg = [a + b for a, b in zip(random_deg, self._uniform(t_s), strict=True)]
        if cfg.noise_sigma_deg > 0:
            rng = keyed_rng(cfg.seed, STREAM_ATTITUDE_NOISE, self.tick(t_s))
            random_deg = [a + b for a, b in zip(random_deg, rng.normal(0.0, cfg.noise_sigma_deg, 3).tolist(),
                                                strict=True)]
        return [d * m * _DEG + b for d, m, b in zip(random_deg, self._mask, self._bias_rad, strict=True)]


@dataclass(frozen=True)
class AttitudeSensorConfig(Validated):
    """Sample rate and rate-estimation interval of the attitude sensor, plus its error."""

    sample_hz: float = number(50.0, 0.0, None, lo_open=True)
    rate_dt_s: float = number(1.0 / 240.0, 0.0, None, lo_open=True)
    error: AttitudeErrorModelConfig = instance(AttitudeErrorModelConfig(), AttitudeErrorModelConfig)


class AttitudeSensorModel:
    """The attitude sensor as a bench sensor: AttitudeSample at sample_hz with the configured error."""

    def __init__(self, config: AttitudeSensorConfig | None = None) -> None:
        self.config = config or AttitudeSensorConfig()
        self._t0_s: float | None = None
        self._errors: AttitudeErrorModel | None = None
        self._next = 0

    def update(self, world: World, t_prev_s: float, t_now_s: float) -> list[AttitudeSample]:
        """Samples due up to t_now_s (rates: Euler-angle derivatives); the grid starts at first t_prev_s."""
        if self._t0_s is None or self._errors is None:
            self._t0_s = float(t_prev_s)
            self._errors = AttitudeErrorModel(self.config.error, self._t0_s, 1.0 / self.config.sample_hz)
        t0_s, errors = self._t0_s, self._errors
        period = 1.0 / self.config.sample_hz
        last = math.floor((t_now_s - t0_s) / period + _EPS_S)
        if last < self._next:
            return []
        times = t0_s + period * np.arange(self._next, last + 1)
        self._next = last + 1
        return self._samples(world, times, t0_s, errors)

    def _samples(self, world: World, times: np.ndarray, t0_s: float,
                 errors: AttitudeErrorModel) -> list[AttitudeSample]:
        """The samples at ``times``, one rover_pose_at for all, the rest in floats (one or two a step)."""
        t_before = np.maximum(times - self.config.rate_dt_s, t0_s)
        rot = world.rover_pose_at(np.concatenate([t_before, times]))[1].tolist()  # a few: the scalar path
        angles = [attitude_one(r) for r in rot]
        n = len(times)
        samples = []
        for k, (t, t_b) in enumerate(zip(times.tolist(), t_before.tolist(), strict=True)):
            before, truth = angles[k], angles[n + k]
            dt = t - t_b
            delta = (truth[0] - before[0], truth[1] - before[1], _wrap_one(truth[2] - before[2]))
            rate = [d / dt for d in delta] if dt > 0 else [0.0, 0.0, 0.0]
            error = errors.error_one(t)
            m_roll, m_pitch = truth[0] + error[0], truth[1] + error[1]
            m_yaw = _wrap_one(truth[2] + error[2])
            samples.append(AttitudeSample(t, m_roll, m_pitch, m_yaw, *rate))
            world.truth.record("attitude", t, roll_rad=truth[0], pitch_rad=truth[1], yaw_rad=truth[2],
                               measured_roll_rad=m_roll, measured_pitch_rad=m_pitch, measured_yaw_rad=m_yaw)
        return samples


def _wrap_one(angle: float) -> float:
    """An angle to [-pi, pi], untouched when already inside (so the truth passes through exactly)."""
    return angle if abs(angle) <= math.pi else (angle + math.pi) % (2 * math.pi) - math.pi

