"""One scan line of the datasheet sensor (bench/sensors/lrf_model.py): mixed pixels, echo, noise, intensity.

Every random draw is a function of the run's seed, the line's number since the draws' origin and the
purpose of the draw (``line_rng``), never of the order in which lines or threads ask: the same seed gives
the same scan whatever else runs. The per-run range bias is a function of the seed alone.

A beam of ``beam_width_deg`` next to a depth edge between two steps (the edge at a uniform random place
between their centres) sees part of the neighbour's surface: echoes within ``merge_gap_m`` merge into a
range between the two weighted by their signals (a mixed pixel); farther apart the stronger echo is
the one reported; against a step without a hit (the sky) the beam just loses signal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.draws import STREAM_LRF_BIAS, STREAM_LRF_EDGES, STREAM_LRF_NOISE, STREAM_LRF_TIME, keyed_rng
from bench.sensors.lrf_model import LrfErrorModel

SALT_NOISE, SALT_EDGES, SALT_TIME = STREAM_LRF_NOISE, STREAM_LRF_EDGES, STREAM_LRF_TIME
SALT_BIAS = STREAM_LRF_BIAS
"""The purposes of the draws (one independent stream each, bench/draws.py)."""
_MASK = (1 << 64) - 1
_CONTINUOUS_CAP_RAD = np.deg2rad(80.0)


def line_rng(seed: int, line_key: int, salt: int) -> np.random.Generator:
    """The generator of one purpose's draws for one line: a function of seed, line number and purpose."""
    return keyed_rng(seed, salt, line_key)


def run_bias_mm(model: LrfErrorModel, seed: int) -> float:
    """The run's range offset (mm), uniform in +-bias_bound_mm: a function of the seed alone."""
    rng = np.random.default_rng([int(seed) & _MASK, SALT_BIAS])
    return float(rng.uniform(-model.bias_bound_mm, model.bias_bound_mm))


def return_signal(model: LrfErrorModel, range_m: np.ndarray, cos_incidence: np.ndarray) -> np.ndarray:
    """Return signal of each step (1: white Kent sheet head-on at 1 m; 0 where nothing was hit)."""
    r = np.asarray(range_m, dtype=float)
    hit = np.isfinite(r) & (r > 0)
    safe = np.where(hit, r, 1.0)
    ratio = model.reflectance / model.reference_reflectance
    return np.where(hit, ratio * np.clip(cos_incidence, 0.0, 1.0) / safe**2, 0.0)


@dataclass(frozen=True, eq=False)
class Echoes:
    """What each step's beam returns after the edges: range (NaN: none), signal, and whether it is mixed."""

    range_m: np.ndarray
    signal: np.ndarray
    mixed: np.ndarray


def edge_pairs(model: LrfErrorModel, range_m: np.ndarray, cos_incidence: np.ndarray,
               step_rad: float) -> np.ndarray:
    """For each pair of neighbouring steps: is there a depth edge (or a silhouette against no hit) between."""
    a, b = range_m[:-1], range_m[1:]
    fa, fb = np.isfinite(a), np.isfinite(b)
    both = fa & fb
    mean = np.where(both, 0.5 * (a + b), 0.0)
    cos = np.clip(np.minimum(cos_incidence[:-1], cos_incidence[1:]), np.cos(_CONTINUOUS_CAP_RAD), 1.0)
    continuous = 2.0 * mean * step_rad * np.sqrt(1.0 - cos**2) / cos
    gap = np.abs(np.where(both, b - a, 0.0))
    return (both & (gap > model.edge_gap_m + continuous)) | (fa ^ fb)


def neighbour_fractions(model: LrfErrorModel, edges: np.ndarray, u: np.ndarray,
                        step_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Fractions of each beam on its left (previous step's) and right (next step's) surface."""
    n = len(edges) + 1
    h = 0.5 * np.deg2rad(model.beam_width_deg) / step_rad  # beam half-width in steps
    left, right = np.zeros(n), np.zeros(n)
    if h <= 0.0:
        return left, right
    right[:-1] = np.where(edges, np.clip((h - u) / (2 * h), 0.0, 0.5), 0.0)
    left[1:] = np.where(edges, np.clip((u - (1.0 - h)) / (2 * h), 0.0, 0.5), 0.0)
    return left, right


def _shifted(values: np.ndarray, by: int, fill: float) -> np.ndarray:
    out = np.full_like(values, fill)
    if by > 0:
        out[by:] = values[:-by]
    else:
        out[:by] = values[-by:]
    return out


def mix_edges(model: LrfErrorModel, range_m: np.ndarray, cos_incidence: np.ndarray, step_rad: float,
              u: np.ndarray) -> Echoes:
    """The echo of every step, its beam shared with a neighbour's surface at depth edges (u: edge places)."""
    signal = return_signal(model, range_m, cos_incidence)
    left, right = neighbour_fractions(model, edge_pairs(model, range_m, cos_incidence, step_rad), u,
                                      step_rad)
    r0 = np.where(np.isfinite(range_m), range_m, 0.0)
    r_l, r_r = _shifted(r0, 1, 0.0), _shifted(r0, -1, 0.0)
    w0 = (1.0 - left - right) * signal
    w_l, w_r = left * _shifted(signal, 1, 0.0), right * _shifted(signal, -1, 0.0)
    m_l = (w0 > 0) & (w_l > 0) & (np.abs(r_l - r0) <= model.merge_gap_m)
    m_r = (w0 > 0) & (w_r > 0) & (np.abs(r_r - r0) <= model.merge_gap_m)
    w_a = w0 + m_l * w_l + m_r * w_r
    r_a = (w0 * r0 + m_l * w_l * r_l + m_r * w_r * r_r) / np.where(w_a > 0, w_a, 1.0)
    candidates_w = np.stack([w_a, np.where(m_l, 0.0, w_l), np.where(m_r, 0.0, w_r)])
    candidates_r = np.stack([r_a, r_l, r_r])
    best = np.argmax(candidates_w, axis=0)
    idx = np.arange(len(r0))
    w, r = candidates_w[best, idx], candidates_r[best, idx]
    mixed = (best > 0) | ((best == 0) & ((m_l & (w_l > 0)) | (m_r & (w_r > 0))))
    return Echoes(np.where(w > 0, r, np.nan), w, mixed & (w > 0))


@dataclass(frozen=True, eq=False)
class MeasuredLine:
    """A measured line: ranges (m, NaN: no echo), intensities, and the truth of the model's own parts."""

    range_m: np.ndarray
    intensity: np.ndarray
    sigma_mm: np.ndarray
    mixed: np.ndarray


def intensities(model: LrfErrorModel, echoes: Echoes) -> np.ndarray:
    """Reported intensity of each step (ME/GE): from range, incidence and reflectance; 0 without echo."""
    r = echoes.range_m
    ok = np.isfinite(r) & (r > 0)
    safe = np.where(ok, r, 1.0)
    value = model.intensity_at_1m * echoes.signal * safe**2 * safe ** (-model.intensity_range_exponent)
    return np.where(ok, np.clip(np.rint(value), 0, 262143), 0).astype(np.int64)


def measure_line(model: LrfErrorModel, range_m: np.ndarray, cos_incidence: np.ndarray, step_rad: float,
                 seed: int, line_key: int, bias_mm: float) -> MeasuredLine:
    """True ranges (m, NaN: no hit) and incidences of one line to what the datasheet sensor reports."""
    n = len(range_m)
    u = line_rng(seed, line_key, SALT_EDGES).random(max(n - 1, 0))
    echoes = mix_edges(model, np.asarray(range_m, dtype=float), np.asarray(cos_incidence, dtype=float),
                       step_rad, u)
    echo = np.isfinite(echoes.range_m) & (echoes.signal >= model.min_signal)
    echoes = Echoes(np.where(echo, echoes.range_m, np.nan), np.where(echo, echoes.signal, 0.0),
                    echoes.mixed & echo)
    sigma = np.where(echo, model.sigma_mm(echoes.signal), 0.0)
    noise_mm = sigma * line_rng(seed, line_key, SALT_NOISE).standard_normal(n) + bias_mm
    measured = echoes.range_m + noise_mm * 1e-3
    return MeasuredLine(measured, intensities(model, echoes), sigma, echoes.mixed)


def reported_time_s(model: LrfErrorModel, t_s: float, seed: int, line_key: int) -> float:
    """The line's timestamp as the sensor gives it: step-0 time (plus any jitter) on the counter's grid."""
    t_ms = t_s * 1000.0
    if model.timestamp_jitter_ms > 0:
        t_ms += model.timestamp_jitter_ms * float(line_rng(seed, line_key, SALT_TIME).standard_normal())
    res = model.timestamp_resolution_ms
    return round(t_ms / res) * res / 1000.0
