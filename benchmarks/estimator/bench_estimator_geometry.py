"""Speed of the estimator geometry: per scan line (geometry + compensation + accumulation) and mesh measure.

Prints JSON. Run: .venv/bin/python benchmarks/estimator/bench_estimator_geometry.py [--lines N] [--points N]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np

from estimator.geometry.compensation import scan_line_points
from estimator.mapping.pipeline import Pipeline, PipelineConfig
from estimator.mapping.reconstruction import Reconstruction
from estimator.protocols.samples import LRF_STEP_S, AttitudeSample, ScanLine, TiltSample
from scenarios.judging.accuracy import MeshReference


def floor_ranges_mm(tilt: np.ndarray, h: float = 1.48, gap: float = 0.1015) -> np.ndarray:
    """Ranges (mm) of the 761 steps to a level floor from a level rover (1 = no echo)."""
    psi = (np.arange(761) - 380) * math.radians(0.25)
    down = np.cos(psi) * np.cos(tilt)  # downward component of the beam
    r = (h - gap * np.cos(tilt)) / np.where(down > 1e-6, down, np.nan)
    return np.where(np.isfinite(r) & (r < 30.0), r * 1e3, 1.0)


def make_lines(n: int) -> list[ScanLine]:
    """n scan lines 50 ms apart, tilt sweeping down from 60 deg at 7 deg/s."""
    lines = []
    for i in range(n):
        t = 0.01 + 0.05 * i
        tilt = np.deg2rad(60.0 - 7.0 * (t + np.arange(761) * LRF_STEP_S))
        lines.append(ScanLine(t, floor_ranges_mm(tilt)))
    return lines


def bench_lines(lines: list[ScanLine]) -> dict[str, float]:
    """Median ms per line: the geometry core, and the whole pipeline (pairing included)."""
    rec = Reconstruction()
    core = []
    for line in lines:
        t0 = time.perf_counter()
        tilt = np.deg2rad(60.0 - 7.0 * (line.t_s + line.step_indices() * LRF_STEP_S))
        pts = scan_line_points(line, tilt, 0.02, 0.1, 0.0)
        rec.add(pts.compensated, pts.uncompensated, line.t_s)
        core.append(time.perf_counter() - t0)
    t_end = lines[-1].t_s + 0.2
    pipe = Pipeline(PipelineConfig(use_wheels=False, average_attitude=True))
    for t in np.arange(0.0, t_end, 0.02):
        pipe.add(AttitudeSample(float(t), 0.02, 0.1, 0.0))
    for t in np.arange(0.0, t_end, 0.01):
        pipe.add(TiltSample(float(t), math.radians(60.0 - 7.0 * t)))
    full = []
    for line in lines:
        t0 = time.perf_counter()
        pipe.add(line)
        full.append(time.perf_counter() - t0)
    assert pipe.stats["lines"] == len(lines)
    rec.to_arrays()
    return {
        "lines": len(lines),
        "median_ms_per_line_geometry_compensation_accumulation": statistics.median(core) * 1e3,
        "median_ms_per_line_pipeline": statistics.median(full) * 1e3,
    }


def bench_mesh(n_points: int, seed: int = 1) -> dict[str, float]:
    """Build a reference mesh of a smooth surface and time the mesh measure of n_points."""
    rng = np.random.default_rng(seed)

    def sample(n: int) -> np.ndarray:
        x, y = rng.uniform(-1.5, 1.0, n), rng.uniform(0.8, 3.2, n)
        return np.column_stack([x, y, 0.05 * np.sin(2 * x) * np.cos(1.5 * y) + 0.02])

    ref_points = sample(n_points)
    t0 = time.perf_counter()
    ref = MeshReference.from_points(ref_points)
    t_build = time.perf_counter() - t0
    pts = sample(n_points)
    t0 = time.perf_counter()
    res = ref.mesh_errors(pts)
    t_measure = time.perf_counter() - t0
    return {
        "mesh_points": n_points,
        "mesh_build_s": t_build,
        "mesh_measure_s": t_measure,
        "mesh_measured": res.n_measured,
        "mesh_mean_abs_error_mm": res.summary().mean * 1e3,
    }


def main() -> None:
    """Run both benchmarks and print one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--lines", type=int, default=200)
    parser.add_argument("--points", type=int, default=100_000)
    args = parser.parse_args()
    out = bench_lines(make_lines(args.lines)) | bench_mesh(args.points)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
