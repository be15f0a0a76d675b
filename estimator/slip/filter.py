"""The project's slip filter: a Kalman filter with the wheel travel as input, and a GLR jump detector.

State: position along the track p (m), slip ratio s and its rate r (1/s). Each line the encoders' travel
increment dc drives the position, p += (1 - s) dc, so the slip is observed only while the wheels turn
(while they stand it is undefined: the estimate says so, the slip and its rate hold, and after a long stand
the slip's uncertainty is reset and its rate starts again from 0).
The Kalman filter follows slow changes (ramps, slow oscillation) with white noise on the slip rate. A
generalised-likelihood-ratio (GLR) test (Willsky and Jones) watches its innovations for the signature of
a slip jump at any line of the last ``glr_window_s``: when the likelihood ratio passes ``glr_threshold``
the state is corrected by the estimated jump, and the covariance grows by its uncertainty. Means are kept
near the physical range; the output is clamped to [0, 1], its sigma the filter's own plus the clamp
distance.

The error budget (docs/slip.md, "The error budget"): a per-line position error sigma_m, white from line to
line, gives a speed error of about 0.78 sigma_m / T^1.5 over a window of T seconds. Each line enters
with the variance factor x (sigma^2 + floor^2): sigma the matcher's own, the floor and the factor
measured online (estimator.slip.noise_scale) for the sharp fits that are off by more than their sigma
and for the errors' correlation over a second; so the filter's effective window, its slip std and the
jump test follow the measured error, not the stated one.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimator.protocols.samples import LRF_ROTATION_S
from estimator.slip.consistency import MIN_LINES, WindowSlip, honest_sigma
from estimator.slip.jump_test import JumpDetector, slip_or_lock
from estimator.slip.noise_scale import NoiseScale, SigmaFloor
from estimator.slip.travel_estimate import TravelEstimate
from estimator.validation import Problem, Validated, integer, number

LINE_S = LRF_ROTATION_S
"""The LRF's line period (s): windows given in seconds become numbers of lines."""
STATE_MARGIN = 0.5
"""The slip state may leave [0, 1] by this much (noise), no further; the output is clamped to [0, 1]."""


def _positive(default: float) -> float:
    spec: float = number(default, 0.0, None, lo_open=True)  # a dataclass field declared as its value
    return spec


@dataclass(frozen=True)
class SlipFilterConfig(Validated):
    """The slip filter's settings: the ONE set of defaults (the onboard [slip] table and the tests use these).

    - ``slip_accel_noise``: white noise on the slip rate (1/s^1.5): ramps of up to 0.2 /s and oscillations
      of 10 s period or more stay within its reach (with the rate's decay, ``slip_rate_tau_s`` > 0, its
      stationary std is slip_accel_noise sqrt(tau / 2)).
    - ``glr_window_s``, ``glr_threshold``, ``jump_min``: the jump detector looks back this far, declares a
      jump when its log-likelihood ratio (chi-square, 1 dof) passes the threshold and the jump is at least
      jump_min; it watches only while the slip std is at most ``glr_start_sigma`` (not the start-up).
    - ``sigma_floor_m``: added (in quadrature) to each line's travel sigma.
    - ``prior_sigma``: slip std at start and after the wheels stood longer than ``stand_reset_s``.
    - ``huber_k``: an innovation beyond this many sigma is weighted down (Huber), for the matcher's heavy
      tails.
    - ``gate_sigma``: a position innovation beyond this many sigma is an outlier; after ``gate_max_rejects``
      consecutive rejections the lines of the last ``relock_window_s`` decide between a new lock of the
      matcher (the position restarts there, the slip keeps its estimate) and a slip step that outran
      the gate (the slip jumps to the step's fitted size; estimator.slip.jump_test.slip_or_lock).
    - ``v_min_mps``: below this commanded speed the wheels stand and the slip is undefined.
    - ``noise_block_s``, ``noise_blocks``, ``noise_min_blocks``, ``noise_prior``, ``noise_max``: each line's
      travel variance is the matcher's sigma^2 times the factor that estimator.slip.noise_scale measures
      from the innovations in blocks of this length, over this many blocks (the prior factor until the
      minimum is in; the factor within [1, noise_max]): the per-line errors' correlation at the slip's
      time scale, so that the slip's std and the jump test's likelihood ratio are honest on terrain
      where the errors do not average out line to line.
    - ``consistency_window_s``: the reported sigma adds the filter's disagreement with a least-squares
      slip over the lines of this window (estimator.slip.consistency): honest where the filter lags a
      change (0: the filter's own sigma). The alarms are judged with the filter's own sigma
      (``SlipEstimate.filter_sigma``).
    - ``slip_rate_tau_s``: the slip rate decays with this time constant between lines (an
      Ornstein-Uhlenbeck rate), so a rate learnt on a rise does not carry the slip past a peak or a step
      (0: no decay, the rate a random walk).
    """

    slip_accel_noise: float = _positive(0.015)
    glr_start_sigma: float = _positive(0.15)
    glr_window_s: float = _positive(2.0)
    glr_threshold: float = _positive(30.0)
    jump_min: float = _positive(0.1)
    sigma_floor_m: float = _positive(0.001)
    prior_sigma: float = _positive(0.5)
    stand_reset_s: float = _positive(1.0)
    gap_reset_s: float = _positive(2.0)
    huber_k: float = _positive(2.5)
    gate_sigma: float = _positive(6.0)
    gate_max_rejects: int = integer(5, 1)
    relock_window_s: float = _positive(3.0)
    v_min_mps: float = _positive(1e-3)
    noise_block_s: float = _positive(1.0)
    noise_blocks: int = integer(20, 1)
    noise_min_blocks: int = integer(3, 1)
    noise_prior: float = number(1.0, 1.0, None)
    noise_max: float = number(25.0, 1.0, None)
    floor_prior_m: float = number(0.003, 0.0, None)
    floor_max_m: float = _positive(0.02)
    floor_window_s: float = _positive(20.0)
    floor_min_lines: int = integer(40, 1)
    consistency_window_s: float = number(2.0, 0.0, None)
    slip_rate_tau_s: float = number(0.0, 0.0, None)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The prior noise factor lies within [1, noise_max], the prior floor within [0, floor_max_m]."""
        if values["noise_prior"] > values["noise_max"]:
            return [("noise_prior", f"{values['noise_prior']!r}: must be at most noise_max "
                                    f"({values['noise_max']!r})")]
        if values["floor_prior_m"] > values["floor_max_m"]:
            return [("floor_prior_m", f"{values['floor_prior_m']!r}: must be at most floor_max_m "
                                      f"({values['floor_max_m']!r})")]
        return []


@dataclass(frozen=True)
class SlipEstimate:
    """Slip ratio with its std (honest where the filter lags a change), the filtered speed and travel,
    at device time t_s."""

    t_s: float
    slip: float
    sigma: float
    v_mps: float
    travel_m: float
    valid: bool
    reason: str = ""
    slip_raw: float = math.nan
    rejected: bool = False
    jumps: int = 0
    filter_sigma: float = math.nan
    """The Kalman filter's own std (``sigma`` adds its disagreement with the recent lines' slope)."""
    evidence_sigma: float = math.nan
    """The std of ``slip_raw`` (unclamped) widened by the same disagreement: how surely it clears an alarm
    threshold (the clamp distance is no doubt about a slip beyond 1)."""


@dataclass(frozen=True)
class SlipState:
    """The filter's public state (for telemetry): mean [p, s, r], its covariance, the jumps found so far."""

    t_s: float
    mean: tuple[float, float, float]
    covariance: tuple[tuple[float, float, float], ...]
    jumps: int
    standing: bool


def _triple(row: np.ndarray) -> tuple[float, float, float]:
    a, b, c = (float(v) for v in row)
    return a, b, c


def _transition(dt: float, dc: float, tau_s: float = 0.0) -> np.ndarray:
    """State transition for one line: p += (1 - s_mid) dc with s_mid = s + g / 2; s += g with g the rate's
    integral over the line (r dt, or r tau (1 - e^(-dt / tau)) for a rate decaying with tau_s); r decays."""
    if tau_s > 0.0:
        decay = math.exp(-dt / tau_s)
        gain = tau_s * (1.0 - decay)
    else:
        decay, gain = 1.0, dt
    return np.array([[1.0, -dc, -0.5 * dc * gain], [0.0, 1.0, gain], [0.0, 0.0, decay]])


class SlipFilter:
    """Slip filter fed per line with a TravelEstimate and the encoders' travel since the previous line."""

    def __init__(self, config: SlipFilterConfig | None = None) -> None:
        self.config = config or SlipFilterConfig()
        self._started = False
        """Whether the state holds an estimate (from the first valid line, and after each gap reset)."""
        self._x = np.zeros(3)
        self._p = np.zeros((3, 3))
        self._t = math.nan
        self._travel = 0.0
        self._stood_s = 0.0
        self._rejects = 0
        self._glr = JumpDetector(1, (0.0, 1.0, 0.0))
        self._lock = JumpDetector(1, (1.0, 0.0, 0.0))
        self._recent: deque[tuple[float, float, float, float, float]] = deque(
            maxlen=max(2, round(self.config.relock_window_s / LINE_S)))
        self._dc = 0.0
        self._window = WindowSlip(max(MIN_LINES, round(self.config.consistency_window_s / LINE_S)))
        self.rejected_total = 0
        self.innovation_sigmas = math.nan
        """The last line's position innovation over its sigma (NaN: the line did not reach the correction)."""
        self.relocks = 0
        self.jumps = 0
        cfg = self.config
        block = max(1, round(cfg.noise_block_s / LINE_S))
        self.floor = SigmaFloor(max(2, round(cfg.floor_window_s / LINE_S)), block, cfg.floor_prior_m,
                                cfg.floor_max_m, cfg.floor_min_lines)
        self.noise = NoiseScale(block, cfg.noise_blocks,
                                cfg.noise_prior, cfg.noise_max, cfg.noise_min_blocks)

    def update(self, est: TravelEstimate, d_cmd_m: float) -> SlipEstimate:
        """Feed one line (invalid estimates only predict) and the commanded travel since the last line."""
        t, cfg = est.t_s, self.config
        self.innovation_sigmas = math.nan
        if est.valid:
            self._travel += est.d_m
        if not self._started or not math.isfinite(self._t) or t - self._t > cfg.gap_reset_s:
            if not est.valid:
                return SlipEstimate(t, math.nan, math.nan, math.nan, math.nan, False,
                                    "no travel estimate yet")
            self._init(t, est.sigma_m)
            return self._output(t, 0.0)
        dt = t - self._t
        self._t = t
        dt_slip = self._watch_stand(dt, d_cmd_m)
        f = _transition(dt_slip, d_cmd_m, cfg.slip_rate_tau_s)
        self._x = f @ self._x + np.array([d_cmd_m, 0.0, 0.0])
        self._p = f @ self._p @ f.T + self._noise(dt_slip, d_cmd_m)
        rejected, self._dc = False, d_cmd_m
        if est.valid:
            rejected = not self._correct(f, self._travel, math.hypot(est.sigma_m, cfg.sigma_floor_m))
        self._remember(self._travel if est.valid else math.nan, math.hypot(est.sigma_m, cfg.sigma_floor_m,
                                                                          self.floor.floor_m))
        return self._output(t, d_cmd_m, dt, rejected)

    def _remember(self, z: float, sigma: float) -> None:
        """Keep this line (commanded travel, measured position, weight, the state after it) for the
        slip-or-lock test."""
        w = 1.0 / (sigma * sigma) if math.isfinite(z) and sigma > 0 else 0.0
        self._recent.append((self._dc, z, w, float(self._x[0]), float(self._x[1])))
        self._window.add(self._dc, z, w)

    @property
    def measured_position_m(self) -> float:
        """The position the lines measured so far (the sum of their travels) that the state's mean tracks."""
        return self._travel

    @property
    def state(self) -> SlipState | None:
        """The filter's state now (None before the first estimate)."""
        if not self._started:
            return None
        p, s, r = (float(v) for v in self._x)
        rows = tuple(_triple(row) for row in self._p)
        return SlipState(self._t, (p, s, r), rows, self.jumps, self._stood_s > 0.0)

    def _init(self, t: float, sigma_m: float) -> None:
        cfg = self.config
        self._started = True
        self._x = np.array([self._travel, 0.0, 0.0])
        self._p = np.diag([max(sigma_m, cfg.sigma_floor_m) ** 2, cfg.prior_sigma**2, cfg.slip_accel_noise**2])
        self._t, self._rejects, self._stood_s = t, 0, 0.0
        self._recent.clear()
        self._window.clear()
        n = max(2, round(cfg.glr_window_s / LINE_S))
        self._glr, self._lock = JumpDetector(n, (0.0, 1.0, 0.0)), JumpDetector(n, (1.0, 0.0, 0.0))

    def _watch_stand(self, dt: float, dc: float) -> float:
        """Time the stand; the time over which the slip moves this line (0 while the wheels stand).

        The slip and its rate hold while the wheels stand: the slip is what the turning wheels lose, and a
        rate carried through a stand would drift the slip by rate x stand. At the restart after a long
        stand the slip is a new unknown: its std is the prior's again about the slip before the stand
        (within [0, 1]), and its rate starts from 0 as at the start (a rate kept there, with the rate's
        small prior std, would drive the new slip along the old trend).
        """
        cfg = self.config
        if dc <= cfg.v_min_mps * dt:
            self._stood_s += dt
            return 0.0
        if self._stood_s >= cfg.stand_reset_s:
            self._p[1:, :] = self._p[:, 1:] = 0.0
            self._p[1:, :1] = 0.0
            self._p[1, 1], self._p[2, 2] = cfg.prior_sigma**2, cfg.slip_accel_noise**2
            self._x[1], self._x[2] = min(max(float(self._x[1]), 0.0), 1.0), 0.0
            self._glr.clear()
            self._lock.clear()
            self._window.clear()
        self._stood_s = 0.0
        return dt

    def _noise(self, dt: float, dc: float) -> np.ndarray:
        """Process noise for one line: white noise on the slip rate, and the encoders' travel."""
        q = np.zeros((3, 3))
        q[1:, 1:] = self.config.slip_accel_noise**2 * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        q[0, 0] = (1e-3 * abs(dc)) ** 2 + 1e-12
        return q

    def _correct(self, f: np.ndarray, z: float, sigma: float) -> bool:
        """Position update, then the jump test; False (state untouched) for a gated outlier."""
        cfg = self.config
        nu = z - float(self._x[0])
        # one line is judged an outlier by its own sigma; the noise factor (the errors' correlation over a
        # second) widens the variance with which it enters the filter
        pred = float(self._p[0, 0]) + sigma * sigma
        self.floor.add(nu, pred, sigma)
        sigma = math.hypot(sigma, self.floor.floor_m)
        ratio = abs(nu) / math.sqrt(float(self._p[0, 0]) + sigma * sigma)
        self.innovation_sigmas = ratio
        if ratio > cfg.gate_sigma:
            if self._rejects < cfg.gate_max_rejects:
                self._rejects += 1
                self.rejected_total += 1
                return False
            self._resolve_rejects(z, sigma)
            return True
        self._rejects = 0
        self.noise.add(max(-cfg.huber_k, min(nu / sigma, cfg.huber_k)))
        r = self.noise.factor * sigma * sigma
        s = float(self._p[0, 0]) + r
        if ratio > cfg.huber_k:  # Huber: a large innovation counts with a proportionally wider variance
            s = float(self._p[0, 0]) + r * ratio / cfg.huber_k
        k = self._p[:, 0] / s
        self._x = self._x + k * nu
        self._p = self._p - np.outer(k, self._p[0])
        self._x[1] = min(max(self._x[1], -STATE_MARGIN), 1.0 + STATE_MARGIN)
        if self._p[1, 1] <= self.config.glr_start_sigma**2:
            self._glr.step(f, k, nu, s)
            self._lock.step(f, k, nu, s)
            self._apply_jump()
        return True

    def _resolve_rejects(self, z: float, sigma: float) -> None:
        """After repeated outliers: a slip step that outran the gate, or a new lock of the matcher."""
        cfg = self.config
        recent = np.array([*self._recent, (self._dc, z, 1.0 / (sigma * sigma), math.nan, math.nan)])
        found = slip_or_lock(recent[:, 0], recent[:, 1], recent[:, 2], recent[0, 3], recent[0, 4])
        if found is None or found[0] == "lock":
            self._relock(z, sigma)
            return
        _, size, var = found
        landing = float(recent[0, 4]) + size
        if not self._slip_jump_ok(size, landing):
            self._relock(z, sigma)
            return
        self._x = np.array([z, landing, 0.0])
        self._p = np.diag([sigma * sigma, min(self.noise.factor * var, cfg.prior_sigma**2),
                           cfg.slip_accel_noise**2])
        self._restart_tests()
        self.jumps += 1

    def _relock(self, z: float, sigma: float) -> None:
        """The matcher holds a new position after repeated outliers: a new lock, not a slip jump.

        The position restarts at the measurement with its sigma; the slip and its rate keep their
        estimate (their covariance with the old position is dropped), and the jump test starts again.
        """
        self._x[0] = z
        self._p[0, :] = self._p[:, 0] = 0.0
        self._p[0, 0] = sigma * sigma
        self._restart_tests()
        self._window.clear()
        self.relocks += 1

    def _restart_tests(self) -> None:
        """After a jump or a new lock is applied: the jump tests and the gate's count start again."""
        self._glr.clear()
        self._lock.clear()
        self._rejects = 0

    def _slip_jump_ok(self, size: float, landing: float) -> bool:
        """A slip jump counts when it is at least jump_min and lands on a slip a wheel can have."""
        return abs(size) >= self.config.jump_min and -STATE_MARGIN <= landing <= 1.0 + STATE_MARGIN

    def _apply_jump(self) -> None:
        """When the GLR test finds a jump, correct the state by it and widen the covariance by its std.

        A slip jump counts only when it explains the innovations better than a jump of the position (a
        new lock of the matcher) would; a position jump that explains them better is applied as such.
        """
        slip, pos = self._glr.best(), self._lock.best()
        if slip is None or pos is None:
            return
        cfg = self.config
        is_slip = slip[0] > pos[0]
        lam, size, err, var = slip if is_slip else pos
        if lam < cfg.glr_threshold:
            return
        if is_slip:
            if not self._slip_jump_ok(size, float(self._x[1] + size * err[1])):
                return  # too small to matter, or a slip no wheel can have: not a slip jump
            var = min(var, cfg.prior_sigma**2)
        self._x = self._x + size * err
        self._p = self._p + var * np.outer(err, err)
        self._restart_tests()
        if is_slip:
            self.jumps += 1
        else:
            self._window.clear()
            self.relocks += 1

    def _output(self, t: float, dc: float, dt: float = 0.0, rejected: bool = False) -> SlipEstimate:
        """Slip clamped to [0, 1], its std (with the clamp distance); invalid while the wheels stand."""
        raw, sv = float(self._x[1]), math.sqrt(max(self._p[1, 1], 0.0))
        v_cmd = dc / dt if dt > 0 else math.nan
        if dt > 0 and v_cmd < self.config.v_min_mps:
            return SlipEstimate(t, math.nan, math.nan, 0.0, float(self._x[0]), False,
                                "wheels stand: no slip is defined", raw, rejected, self.jumps)
        slip = min(max(raw, 0.0), 1.0)
        reason = "travel estimate rejected as an outlier (innovation gate)" if rejected else ""
        own = math.hypot(sv, raw - slip)
        window = self._window.fit() if self.config.consistency_window_s > 0 else None
        sigma = honest_sigma(slip, own, window, self.config.prior_sigma)
        return SlipEstimate(t, slip, sigma, (1.0 - raw) * v_cmd, float(self._x[0]),
                            True, reason, raw, rejected, self.jumps, own,
                            honest_sigma(slip, sv, window, self.config.prior_sigma))


def step_delay_s(config: SlipFilterConfig | None = None, v_cmd_mps: float = 0.02, dt_s: float = LINE_S,
                 sigma_m: float = 0.003) -> float:
    """Detection delay: time for the noise-free filter's slip to cross 0.5 after a true slip step 0 -> 1."""
    f = SlipFilter(config)
    t, x, dc = 0.0, 0.0, v_cmd_mps * dt_s
    for _ in range(int(20 / dt_s)):
        f.update(TravelEstimate(t, x, dc, sigma_m, True), dc)
        t += dt_s
        x += dc
    t_step = t - dt_s
    for _ in range(int(60 / dt_s)):
        if f.update(TravelEstimate(t, x, 0.0, sigma_m, True), dc).slip >= 0.5:
            return t - t_step
        t += dt_s
    return math.inf
