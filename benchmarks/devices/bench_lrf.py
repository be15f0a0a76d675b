"""Benchmark of the LRF model: 200 scan lines (a 90 -> 20 deg sweep) over a ~100k-triangle mesh, one core.

Prints one JSON object: per-line time (median, p99) of LrfModel.update as the world calls it at
240 Hz, and where the time of a line goes (geometry build, rayTestBatch, result conversion, the
rest: noise, range encoding and truth record).
"""

from __future__ import annotations

import json
import time

import numpy as np
import pybullet as p

from bench.rover.tilt_motor import TiltMotor, TiltMotorConfig, sweep_plan
from bench.sensors.lrf import LrfModel, LrfModelConfig, ray_test, results_to_arrays

PHYSICS_DT_S = 1.0 / 240.0
GRID = 224  # 223 x 223 cells x 2 = 99,458 triangles
SIZE_M = 20.0


def terrain_mesh(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N,3) and triangle indices of a rolling terrain with a few bumps, the rover at y = 0."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(-SIZE_M / 2, SIZE_M / 2, GRID)
    x, y = np.meshgrid(xs, xs + SIZE_M / 2 - 1.0)
    z = np.zeros_like(x)
    for _ in range(6):
        kx, ky, phase = rng.uniform(0.2, 1.0), rng.uniform(0.2, 1.0), rng.uniform(0, 2 * np.pi)
        z += 0.04 * np.sin(kx * x + ky * y + phase)
    for cx, cy in rng.uniform([-3, 2], [3, 8], (5, 2)):
        z += 0.3 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / 0.1)
    vertices = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(GRID - 1), np.arange(GRID - 1), indexing="ij")
    a = (i * GRID + j).ravel()
    b, c = a + 1, a + GRID
    triangles = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, c + 1], 1)])
    return vertices, triangles.ravel()


class Truth:
    """Truth sink that keeps only a count (the benchmark measures the model, not the log)."""

    def __init__(self) -> None:
        self.count = 0

    def record(self, channel: str, t_s: float, **values: object) -> None:
        """Count one record."""
        self.count += 1


class BenchWorld:
    """DIRECT client with the mesh; rover at 0.02 m/s heading +Y, rocking by a few degrees."""

    def __init__(self) -> None:
        self.client_id = p.connect(p.DIRECT)
        self.truth = Truth()
        vertices, indices = terrain_mesh()
        t0 = time.perf_counter()
        shape = p.createCollisionShape(p.GEOM_MESH, vertices=vertices.tolist(), indices=indices.tolist(),
                                       flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=self.client_id)
        p.createMultiBody(0, shape, physicsClientId=self.client_id)
        self.mesh_build_s = time.perf_counter() - t0
        self.triangles = len(indices) // 3

    def rover_pose_at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scripted world_from_rover at the given times (Rz Rx Ry with small pitch and roll)."""
        t = np.asarray(t_s, dtype=float)
        pos = np.stack([np.zeros_like(t), 0.02 * t, np.full_like(t, 0.05)], axis=1)
        pitch, roll = np.deg2rad(3.0) * np.sin(0.5 * t), np.deg2rad(2.0) * np.sin(0.3 * t)
        cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
        rot = np.zeros((len(t), 3, 3))
        rot[:, 0, 0], rot[:, 0, 2] = cr, sr
        rot[:, 1, 0], rot[:, 1, 1], rot[:, 1, 2] = sp * sr, cp, -sp * cr
        rot[:, 2, 0], rot[:, 2, 1], rot[:, 2, 2] = -cp * sr, sp, cp * cr
        return pos, rot


def per_line_update_ms(world: BenchWorld) -> tuple[list[float], int]:
    """Run the sweep at 240 Hz; time each update that yields a line."""
    motor = TiltMotor()
    motor.run_plan(sweep_plan(90.0, 20.0, 7.0))
    lrf = LrfModel(LrfModelConfig(range_noise_mm=3.0, seed=1), motor)
    times_ms, hits = [], 0
    for k in range(round(10.0 / PHYSICS_DT_S)):
        t0 = time.perf_counter()
        lines = lrf.update(world, k * PHYSICS_DT_S, (k + 1) * PHYSICS_DT_S)
        dt_ms = (time.perf_counter() - t0) * 1e3
        if lines:
            times_ms.append(dt_ms)
            hits += sum(int(np.count_nonzero(line.ranges_mm >= 100)) for line in lines)
    return times_ms, hits


def breakdown_ms(world: BenchWorld) -> dict[str, list[float]]:
    """Time the parts of each of the 200 lines separately."""
    motor = TiltMotor()
    motor.run_plan(sweep_plan(90.0, 20.0, 7.0))
    motor.start(0.0)
    lrf = LrfModel(LrfModelConfig(range_noise_mm=3.0, seed=1), motor)
    parts: dict[str, list[float]] = {"geometry": [], "ray_test_batch": [], "conversion": [], "rest": []}
    cfg = lrf.config
    for n in range(200):
        t_line = n * cfg.rotation_s
        motor.advance(t_line + cfg.last_step_offset_s)
        t0 = time.perf_counter()
        rays = lrf.line_rays(world, t_line)
        to = rays.origin + cfg.max_range_m * rays.direction
        t1 = time.perf_counter()
        results = ray_test(world.client_id, rays.origin, to)
        t2 = time.perf_counter()
        results_to_arrays(results)
        t3 = time.perf_counter()
        lrf.measure(world, rays)  # casts again; its non-cast remainder is estimated below
        t4 = time.perf_counter()
        for key, value in zip(parts, (t1 - t0, t2 - t1, t3 - t2, (t4 - t3) - (t3 - t1)), strict=True):
            parts[key].append(value * 1e3)
    return parts


def conversion_variants_us(world: BenchWorld, repeat: int = 200) -> dict[str, float]:
    """Median time of ways to turn one line's rayTestBatch tuples into id and fraction arrays."""
    motor = TiltMotor(TiltMotorConfig(initial_deg=45.0))
    lrf = LrfModel(LrfModelConfig(), motor)
    rays = lrf.line_rays(world, 0.0)
    results = ray_test(world.client_id, rays.origin, rays.origin + 30.0 * rays.direction)
    variants = {
        "fromiter_itemgetter (used)": results_to_arrays,
        "list_comprehension": lambda r: (np.array([x[0] for x in r]), np.array([x[2] for x in r])),
        "zip_star": lambda r: tuple(np.array(v) for v in list(zip(*r, strict=True))[0:3:2]),
        "zip_star_with_hit_positions": lambda r: tuple(np.array(v) for v in list(zip(*r, strict=True))[:4]),
    }
    out = {}
    for name, convert in variants.items():
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            convert(results)
            times.append(time.perf_counter() - t0)
        out[name] = round(float(np.median(times)) * 1e6, 1)
    return out


def main() -> None:
    """Run the benchmark and print one JSON object."""
    world = BenchWorld()
    times_ms, valid = per_line_update_ms(world)
    parts = breakdown_ms(world)
    variants = conversion_variants_us(world)
    result = {
        "benchmark": "lrf_scan_line",
        "lines": len(times_ms),
        "rays_per_line": 761,
        "triangles": world.triangles,
        "threads": 1,
        "mesh_build_s": round(world.mesh_build_s, 3),
        "valid_ranges_fraction": round(valid / (761 * max(len(times_ms), 1)), 3),
        "per_line_ms": {"median": round(float(np.median(times_ms)), 3),
                        "p99": round(float(np.percentile(times_ms, 99)), 3),
                        "max": round(float(np.max(times_ms)), 3)},
        "breakdown_median_ms": {k: round(float(np.median(v)), 3) for k, v in parts.items()},
        "conversion_variants_median_us": variants,
        "target_median_ms": 2.0,
    }
    p.disconnect(world.client_id)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
