"""Table 3 of the paper: point error of a standing rover's scan under random attitude errors.

The standing rover (flat ground) sweeps its LRF from 75 down to 45 deg at 7 deg/s (about 86 lines,
0.35 deg apart) in the real bench world. Attitude sensors with a uniform error of +-1/2/3 deg
(one draw per scan line; pitch only, roll only, both) run beside each other on the same world.
Every point in the paper's region is compensated once with the measured and once with the true
attitude; the mean of equation 2 between the two, over all points and seeds, is Table 3.

The pivot: equation 1 turns points about the rover-frame origin (the front-wheel contact centre).
The paper's numbers fit only an error that turns points about the LRF itself (roll about the Y_L
axis, which leaves points straight ahead of the LRF untouched), so the table is computed both ways
and the LRF pivot (the tilt axis point (0, 0, 1.48) m) is the one compared with the paper.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.rover.tilt_motor import MoveTo, TiltMotor, TiltMotorConfig
from bench.sensors.attitude import AttitudeErrorModelConfig, AttitudeSensorConfig, AttitudeSensorModel
from bench.sensors.lrf import LrfModel, LrfModelConfig
from bench.truth import TruthLog
from bench.world import World, WorldConfig
from estimator.geometry.compensation import level_points, rover_from_scan, valid_ranges
from estimator.geometry.region import PAPER_REGION
from estimator.protocols.samples import AttitudeSample, ScanLine, TiltSample
from estimator.validation import (
    BadValueError,
    Problem,
    Validated,
    check_numbers,
    custom,
    integer,
    number,
    show,
)
from scenarios.judging.judge import start_level_from_world
from scenarios.reproduce.common import (
    checks_passed,
    format_table,
    print_block,
    print_checks,
    seeds_of,
    sub_seed,
    within_fraction,
)

PAPER_MM = {"pitch_only": [21.15, 39.28, 65.46], "roll_only": [14.56, 24.93, 43.28],
            "pitch_and_roll": [27.16, 50.21, 82.93]}
"""Table 3 of the paper (mm) at +-1, +-2, +-3 deg."""
CASES = {"pitch_only": "pitch", "roll_only": "roll", "pitch_and_roll": "both"}
"""Table 3's cases and the attitude-error axes of each."""
BOUNDS_DEG = (1.0, 2.0, 3.0)
LRF_PIVOT_M = np.array([0.0, 0.0, 1.48])
"""The tilt-axis point of the rover frame: where the LRF pivot turns the error."""
PIVOTS = {"lrf": LRF_PIVOT_M, "rover_origin": None}
TOLERANCE = 0.20
WHY = ("Equation 1 literally turns points about the rover-frame origin (front-wheel contact centre, "
       "on the ground): a roll error then moves a ground point only by its lateral distance |X| times "
       "the angle, and the roll-only column comes out about 3 times below the paper's. The paper says "
       "a roll error has no effect on points on the Y_L axis, i.e. the error turns points about the "
       "LRF's own origin, 1.48 m up, which moves them by their distance from that axis times the angle; "
       "with that pivot all nine values fall near the table. So the LRF pivot (tilt axis point "
       "(0, 0, 1.48) m) is the one compared.")


def _bounds(value: Any) -> tuple[float, ...]:
    """A non-empty array of error bounds in (0, 10] deg."""
    if isinstance(value, str) or not isinstance(value, list | tuple) or not value:
        raise BadValueError(f"{show(value)} is not allowed; allowed: a non-empty array of angles "
                            "0 < value <= 10 deg")
    return check_numbers(value, len(value), 0.0, 10.0, lo_open=True)


@dataclass(frozen=True)
class Table3Config(Validated):
    """The standing sweep and the error draws of Table 3."""

    seeds: int = integer(10, 1, doc="error draws per bound")
    bounds_deg: tuple[float, ...] = custom(BOUNDS_DEG, _bounds, schema={
        "type": "array", "items": {"type": "number", "exclusiveMinimum": 0, "maximum": 10}, "minItems": 1})
    tilt_from_deg: float = number(75.0, 20.0, 90.0)
    tilt_to_deg: float = number(45.0, 20.0, 90.0)
    rate_deg_s: float = number(7.0, 0.0, 7.0, lo_open=True)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The sweep moves."""
        if values["tilt_from_deg"] == values["tilt_to_deg"]:
            return [("tilt_to_deg", f"{values['tilt_to_deg']!r} is not allowed; allowed: any angle but "
                                    "tilt_from_deg")]
        return []

    @property
    def sweep_s(self) -> float:
        """Duration of the sweep."""
        return abs(self.tilt_from_deg - self.tilt_to_deg) / self.rate_deg_s


class _PrivateTruth:
    """The world as an attitude sensor sees it, with a truth log of its own (many sensors, one world)."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.truth = TruthLog()

    def rover_pose_at(self, t_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """The world's pose history."""
        return self.world.rover_pose_at(t_s)


class _Tap:
    """A bench sensor that keeps an attitude sensor's samples to itself."""

    def __init__(self, model: AttitudeSensorModel) -> None:
        self.model = model
        self.samples: list[AttitudeSample] = []
        self._view: _PrivateTruth | None = None

    def update(self, world: World, t_prev_s: float, t_now_s: float) -> list:
        """Run the sensor; keep its samples."""
        self._view = self._view or _PrivateTruth(world)
        self.samples.extend(self.model.update(self._view, t_prev_s, t_now_s))
        return []


@dataclass
class StandingScan:
    """The recorded sweep: lines, tilt samples, true rover attitude and hit points, sensor samples."""

    lines: list[ScanLine]
    tilt: list[TiltSample]
    rover_truth: dict
    lrf_truth: dict
    samples: dict[tuple, list[AttitudeSample]]
    step_s: float


def error_configs(cfg: Table3Config) -> dict[tuple, AttitudeErrorModelConfig]:
    """One error config per (case, bound, seed); the cases of one bound and seed share their draws."""
    out = {}
    for b, bound in enumerate(cfg.bounds_deg):
        for seed in range(cfg.seeds):
            for case, axes in CASES.items():
                out[(case, b, seed)] = AttitudeErrorModelConfig(mode="uniform", bound_deg=bound, axes=axes,
                                                           per_line_s=LrfModelConfig.rotation_s,
                                                           seed=sub_seed(3, b, seed))
    return out


def record_scan(cfg: Table3Config) -> StandingScan:
    """Run the standing sweep once in the bench with every attitude sensor plugged in."""
    world = World(WorldConfig(terrain_kind="flat", speed_m_s=0.0))
    try:
        tilt = TiltMotor(TiltMotorConfig(initial_deg=cfg.tilt_from_deg))
        tilt.run_plan([MoveTo(cfg.tilt_to_deg, cfg.rate_deg_s)])
        lrf = LrfModel(LrfModelConfig(), tilt)
        taps = {key: _Tap(AttitudeSensorModel(AttitudeSensorConfig(error=err)))
                for key, err in error_configs(cfg).items()}
        for sensor in (tilt, lrf, *taps.values()):
            world.add_sensor(sensor)
        world.run_until(cfg.sweep_s)
        samples = world.drain()
        return StandingScan([s for s in samples if isinstance(s, ScanLine)],
                            [s for s in samples if isinstance(s, TiltSample)],
                            world.truth.channel("rover"), world.truth.channel("lrf"),
                            {key: tap.samples for key, tap in taps.items()}, lrf.config.step_s)
    finally:
        world.close()


@dataclass(frozen=True, eq=False)
class LinePoints:
    """Rover-frame points of one line in the region, its true attitude and hit points."""

    t_s: float
    rover: np.ndarray
    true_roll: float
    true_pitch: float
    hit_level: np.ndarray


def line_points(scan: StandingScan) -> list[LinePoints]:
    """Points of every line inside the paper's region (judged on the error-free point)."""
    tilt_t = np.array([s.t_s for s in scan.tilt])
    tilt_rad = np.array([s.tilt_rad for s in scan.tilt])
    rot, origin = start_level_from_world(scan.rover_truth)
    hit_index = {round(float(t), 6): i for i, t in enumerate(scan.lrf_truth["t"])}
    out = []
    for line in scan.lines:
        valid = valid_ranges(line.ranges_mm)
        steps = line.step_indices()[valid]
        tilt = np.interp(line.t_s + steps * scan.step_s, tilt_t, tilt_rad)
        pts = rover_from_scan(line.ranges_mm[valid] * 1e-3, steps, tilt)
        t_mid = line.t_s + 0.025
        roll = float(np.interp(t_mid, scan.rover_truth["t"], scan.rover_truth["roll"]))
        pitch = float(np.interp(t_mid, scan.rover_truth["t"], scan.rover_truth["pitch"]))
        keep = PAPER_REGION.contains(level_points(pts, roll, pitch))
        hits = scan.lrf_truth["hit_points_world"][hit_index[round(line.t_s, 6)]][steps]
        out.append(LinePoints(line.t_s, pts[keep], roll, pitch, ((hits - origin) @ rot.T)[keep]))
    return out


def measured_attitude(samples: list[AttitudeSample], t_line_s: float) -> tuple[float, float]:
    """(roll, pitch) of the first sample within the line (one error draw per line)."""
    times = np.array([s.t_s for s in samples])
    i = int(np.searchsorted(times, t_line_s - 1e-9))
    return samples[i].roll_rad, samples[i].pitch_rad


def case_error_mm(lines: list[LinePoints], samples: list[AttitudeSample], pivot: np.ndarray | None) -> float:
    """Mean equation-2 error (mm) of every region point: measured vs true attitude, about the pivot."""
    errs = []
    for ln in lines:
        roll, pitch = measured_attitude(samples, ln.t_s)
        est = level_points(ln.rover, roll, pitch, pivot=pivot)
        true = level_points(ln.rover, ln.true_roll, ln.true_pitch, pivot=pivot)
        errs.append(np.linalg.norm(est - true, axis=1))
    return float(np.mean(np.concatenate(errs)) * 1e3)


def compute(cfg: Table3Config) -> dict:
    """Table 3 for both pivots (mm), the truth check and the point count."""
    scan = record_scan(cfg)
    lines = line_points(scan)
    tables = {}
    for name, pivot in PIVOTS.items():
        tables[name] = {case: [float(np.mean([case_error_mm(lines, scan.samples[(case, b, s)], pivot)
                                              for s in range(cfg.seeds)]))
                               for b in range(len(cfg.bounds_deg))] for case in CASES}
    free = np.concatenate([level_points(ln.rover, ln.true_roll, ln.true_pitch) for ln in lines])
    hits = np.concatenate([ln.hit_level for ln in lines])
    return {"tables": tables, "lines": len(scan.lines), "points_per_seed": len(free),
            "error_free_vs_truth_mm": float(np.mean(np.linalg.norm(free - hits, axis=1)) * 1e3)}


def checks_of(table: dict, bounds_deg: tuple[float, ...]) -> dict[str, bool]:
    """Every value within +-20 % of the paper's, and roll < pitch < both at every bound."""
    checks = {}
    for b, bound in enumerate(bounds_deg):
        tag = f"{bound:g}deg"
        paper_b = BOUNDS_DEG.index(bound) if bound in BOUNDS_DEG else None
        if paper_b is not None:
            for case in CASES:
                checks[f"{case}_{tag}_within_20pct"] = within_fraction(
                    table[case][b], PAPER_MM[case][paper_b], TOLERANCE)
        checks[f"order_{tag}_roll_lt_pitch_lt_both"] = bool(
            table["roll_only"][b] < table["pitch_only"][b] < table["pitch_and_roll"][b])
    return checks


def ratios(table: dict, bounds_deg: tuple[float, ...]) -> dict:
    """Project value / paper value, per case and bound (nan where the paper has no column)."""
    return {case: [table[case][b] / PAPER_MM[case][BOUNDS_DEG.index(bd)] if bd in BOUNDS_DEG
                   else math.nan for b, bd in enumerate(bounds_deg)] for case in CASES}


def report(cfg: Table3Config, computed: dict) -> dict:
    """The JSON result of the reproduction."""
    lrf, origin = computed["tables"]["lrf"], computed["tables"]["rover_origin"]
    checks = checks_of(lrf, cfg.bounds_deg)
    return {"table3": lrf, "table3_pivot_rover_origin": origin, "paper": PAPER_MM,
            "ratio_to_paper": ratios(lrf, cfg.bounds_deg),
            "ratio_to_paper_pivot_rover_origin": ratios(origin, cfg.bounds_deg),
            "bounds_deg": list(cfg.bounds_deg), "seeds": cfg.seeds, "pivot": "lrf", "why": WHY,
            "lines": computed["lines"], "points_per_seed": computed["points_per_seed"],
            "error_free_vs_truth_mm": computed["error_free_vs_truth_mm"],
            "checks": checks, "passed": checks_passed(checks)}


def table_text(result: dict) -> str:
    """Project (both pivots) beside the paper, with the ratio."""
    rows = []
    for case in CASES:
        for b, bound in enumerate(result["bounds_deg"]):
            paper = PAPER_MM[case][BOUNDS_DEG.index(bound)] if bound in BOUNDS_DEG else math.nan
            rows.append([case, f"+-{bound:g}", result["table3"][case][b],
                         result["table3_pivot_rover_origin"][case][b], paper,
                         result["ratio_to_paper"][case][b]])
    return format_table(["case", "deg", "lrf_pivot_mm", "origin_pivot_mm", "paper_mm", "ratio"], rows)


def run(cfg: Table3Config) -> dict:
    """Compute, print and return the Table 3 reproduction."""
    result = report(cfg, compute(cfg))
    print_block(f"Table 3 ({cfg.seeds} seeds, {result['lines']} lines, {result['points_per_seed']} "
                f"points per seed; compared pivot: LRF)", table_text(result))
    print_checks(result["checks"])
    return result


def main(args: argparse.Namespace | None = None) -> dict:
    """``rover-bench reproduce table3 [--seeds N]`` (default 10 seeds)."""
    return run(Table3Config(seeds=seeds_of(args, 10)))
