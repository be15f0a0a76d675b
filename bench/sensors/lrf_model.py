"""The LRF's error model as one table: every figure of the ``datasheet`` preset with its source.

Presets (``[lrf] preset`` of a scenario):

- ``ideal``: the bench's model before this table (the paper's Figure 15 set-up): Gaussian range noise
  of ``[lrf] noise_mm``, the same at every range and angle, no bias, a constant intensity, only the
  no-echo and too-near codes, timestamps exactly one rotation apart. ``error_model("ideal")`` is None
  and the LRF model draws as it always did.
- ``datasheet``: the UTM-30LX-EW/UXM-30LX-EW as its datasheet and the wire captures describe it
  (``LrfErrorModel`` below; bench/sensors/lrf_datasheet.py applies it to a line).

Each field's ``doc`` names the figure's source: a datasheet statement (SCIP.md of the reference, the
nearest model whose figures are public, the UTM-30LX-EW), a capture (``uxm_30lx_e_r.txt``,
``utm_30lx_r.txt``: read once to measure, never at run time) or "assumed" with the reason.

The return signal of a step is ``S = (reflectance / reference_reflectance) * cos(incidence) / r**2``
(r in m; 1 for white Kent sheet met head-on at 1 m). Range noise is
``sigma = hypot(noise_floor_mm, noise_mm_per_m / sqrt(S))`` (shot-noise-limited timing: sigma grows as
1/sqrt(signal), so linearly with range and as 1/sqrt(cos) with incidence); a step whose signal is below
that of white at ``detect_range_white_m`` has no echo.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimator.errors import ConfigError
from estimator.validation import (
    Problem,
    Validated,
    check_table,
    format_problems,
    integer,
    number,
    table_schema,
)

PRESETS = ("ideal", "datasheet")
"""The sensor presets a scenario can choose (``[lrf] preset``); ``datasheet`` is the default."""
DEFAULT_PRESET = "datasheet"


@dataclass(frozen=True)
class LrfErrorModel(Validated):
    """The datasheet sensor's parameters, each with its source (the ``doc`` of its field)."""

    reference_reflectance: float = number(
        0.9, 0.0, 1.0, lo_open=True,
        doc="datasheet: the UTM-30LX-EW's ranges and accuracy are stated for white Kent sheet "
            "(diffuse reflectance about 90 %)")
    reflectance: float = number(
        0.25, 0.0, 1.0, lo_open=True,
        doc="assumed: dry soil or sand at 905 nm reflects 15-35 %; the bench's terrain has no material, so "
            "one figure for every surface")
    noise_floor_mm: float = number(
        3.0, 0.0, 100.0,
        doc="capture uxm_30lx_e_r.txt (GD scan, 0.34-3.2 m): the median absolute difference of neighbouring "
            "steps is 3.0 mm (MAD 4.4 mm, so sigma <= 3.1 mm with the scene's own shape; second differences "
            "2.4 mm)")
    noise_mm_per_m: float = number(
        0.659, 0.0, 100.0,
        doc="datasheet: +-50 mm from 10 to 30 m read as bias_bound_mm + 2 sigma at 30 m on white Kent sheet "
            "head-on, sigma(30 m) = 20 mm = hypot(3, 30 k): k = 0.659 mm/m (then +-24.5 mm at 10 m, inside "
            "the +-30 mm the datasheet states from 0.1 to 10 m)")
    bias_bound_mm: float = number(
        10.0, 0.0, 100.0,
        doc="assumed: one range offset per run, uniform in +-bias_bound_mm, drawn from the seed; the "
            "datasheet's accuracy band is split as 10 mm of offset and 2 sigma of noise")
    detect_range_white_m: float = number(
        60.0, 0.1, 1000.0,
        doc="capture utm_30lx_r.txt (PP DMAX:60000): white Kent sheet head-on still echoes at 60 m, so a "
            "step whose signal is below (1/60)**2 of white at 1 m has no echo (code 1): dark, far or grazing "
            "ground. The UXM-30LX-E's PP says DMAX:100000 (its own sheet is not public)")
    intensity_at_1m: float = number(
        2940.0, 0.0, 262143.0,
        doc="capture utm_30lx_r.txt (ME scan): medians of the reported intensity by range bin from 1 to 6 m "
            "fit 2940 * r**-0.22; the capture's scene is taken as white head-on (it is not known)")
    intensity_range_exponent: float = number(
        0.22, 0.0, 4.0,
        doc="capture utm_30lx_r.txt (ME scan): the fit above (the sensor's intensity output is compressed: "
            "it falls far slower than the 1/r**2 of the return signal)")
    beam_width_deg: float = number(
        0.3, 0.0, 5.0,
        doc="assumed: no beam divergence is in the reference; about one step (0.25 deg) wide, so a beam "
            "next to a depth edge sees up to half of its neighbour's surface")
    merge_gap_m: float = number(
        0.9, 0.0, 100.0,
        doc="assumed: two echoes nearer than half a pulse length (about 6 ns, c t / 2 = 0.9 m; not "
            "published) merge into one range between them (a mixed pixel); farther apart the sensor, "
            "single-echo, reports the stronger")
    edge_gap_m: float = number(
        0.05, 0.0, 10.0,
        doc="assumed: a jump of more than this (beyond the slope of a continuous surface between two "
            "steps) is a depth edge; below it the footprint's mixing is part of the noise")
    timestamp_resolution_ms: float = number(
        1.0, 0.0, 1000.0, lo_open=True,
        doc="captures: the counter is whole milliseconds (II TIME and TM1; ten TM1 requests in "
            "uxm_30lx_e_r.txt read 3292603..3292611, steps of 1, 1, 1, 1, 0, 1, 1, 1, 1 ms): a line's "
            "timestamp is its step-0 time rounded to the millisecond")
    timestamp_jitter_ms: float = number(
        0.0, 0.0, 100.0,
        doc="captures: each holds one scan, so no scan-to-scan jitter can be measured beyond the 1 ms "
            "quantisation (sigma 0.29 ms); a Gaussian jitter of this sigma may be added (0: none)")
    echoes: int = integer(
        1, 1, 1,
        doc="captures: the UXM-30LX-E's PP and II name no multi-echo (MESM STANDARD/CLASSIC, no ND/NE "
            "exchange), so the model gives one echo per step (the only value allowed)")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The surface reflects no more than the reference it is measured against."""
        if values["reflectance"] > values["reference_reflectance"] * 1.2:
            return [("reflectance", f"{values['reflectance']!r} is out of range; allowed: at most 1.2 x "
                                    "reference_reflectance (a retro-reflector is not a terrain)")]
        return []

    @property
    def min_signal(self) -> float:
        """The weakest return signal that still echoes (white head-on at detect_range_white_m)."""
        return 1.0 / self.detect_range_white_m**2

    def sigma_mm(self, signal: Any) -> Any:
        """Range noise (mm, one sigma) of a return signal (array or float; 1 = white head-on at 1 m)."""
        s = np.maximum(np.asarray(signal, dtype=float), 1e-12)
        return np.hypot(self.noise_floor_mm, self.noise_mm_per_m / np.sqrt(s))

    def white_sigma_mm(self, range_m: float) -> float:
        """Range noise (mm) on white Kent sheet head-on at range_m (the datasheet's condition)."""
        return math.hypot(self.noise_floor_mm, self.noise_mm_per_m * range_m)


def check_params(preset: str, params: Mapping[str, Any], path: str = "params") -> list[Problem]:
    """Every problem of a preset's parameter overrides: unknown names (naming the known ones), values."""
    if preset == "ideal":
        return [(f"{path}.{key}", "the ideal preset takes no parameters (its noise is [lrf] noise_mm); "
                                  f"the datasheet preset takes: {', '.join(parameter_names())}")
                for key in params]
    return check_table(LrfErrorModel, params, path)[1]


def parameter_names() -> tuple[str, ...]:
    """The parameters of the datasheet table, in order."""
    return tuple(LrfErrorModel.__dataclass_fields__)


def error_model(preset: str = DEFAULT_PRESET,
                params: Mapping[str, Any] | None = None) -> LrfErrorModel | None:
    """The error model of a preset with its overrides (None for ``ideal``); ConfigError naming the known."""
    params = dict(params or {})
    if preset not in PRESETS:
        raise ConfigError(format_problems("lrf", [("preset", f"{preset!r} is not a sensor preset; allowed: "
                                                             f"{', '.join(PRESETS)}")]))
    problems = check_params(preset, params)
    if problems:
        raise ConfigError(format_problems(f"lrf preset {preset!r}", problems))
    return None if preset == "ideal" else LrfErrorModel(**params)


LRF_PARAMS_SCHEMA = table_schema(LrfErrorModel, doc="overrides of the datasheet preset's parameters")
"""JSON Schema of ``[lrf] params`` (the datasheet table's fields; the ideal preset takes none)."""
