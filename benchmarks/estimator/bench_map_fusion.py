"""The fused reference map against the standing sweep's map on the same recorded lines. JSON.

A scenario is run once in direct mode (``--set`` overrides as ``rover-bench run``), and the lines its
onboard slip stage was given are kept (``--cache``, a pickle per run). The onboard slip stage
(estimator.onboard.slip_stage.OnboardSlip) then replays those identical lines twice: with the standing
map alone (``map_fusion`` off: the live run's records, checked) and with the fused map. Per variant:
the slip RMSE and the alarm delays (the scenarios' own metrics, scenarios.judging.slip_metrics), the
per-line travel RMSE, the map's error against the true surface (the terrain's triangle mesh) on the
nodes the fusion changed (at a quarter, half, three quarters and the end of the drive; a best-fit plane
removed from the difference: the standing map's attitude offset is no error of either), the lines fused
and the CPU time per moving line of the stage and of fusing one line (``time.process_time``).

    .venv/bin/python benchmarks/estimator/bench_map_fusion.py slip_ramp --seed 3
    .venv/bin/python benchmarks/estimator/bench_map_fusion.py slip_ramp --seed 3 --set lrf.preset=datasheet
    .venv/bin/python benchmarks/estimator/bench_map_fusion.py slip_ramp --fusion weight_cap=2
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import pickle
import time
from pathlib import Path
from typing import Any

import numpy as np

from estimator.onboard.slip_stage import OnboardSlip
from estimator.slip.map_fusion import MapFusion, MapFusionConfig
from estimator.slip.travel import TravelConfig, reference_map

CACHE = Path("/tmp/map_fusion_lines")
SNAPSHOTS = (0.25, 0.5, 0.75, 1.0)
"""Fractions of the drive's moving lines after which the map is compared with the truth."""


def _scenario(name: str, seed: int | None, sets: list[str]):
    """The library scenario (or file) in direct mode with the overrides of ``--set``."""
    from scenarios.suite.overrides import load, parse_sets

    return load(name, parse_sets(sets), seed=seed, mode="direct")


def mesh_height(terrain: Any, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The height of the terrain's triangle mesh (what PyBullet collides with and the LRF's rays hit) at
    world (x, y): two triangles per grid cell split along the diagonal (iy, ix)-(iy + 1, ix + 1)
    (bench.terrain.heightfield.grid_triangles), not the bilinear ``height_at``."""
    xs, ys, z = terrain.xs, terrain.ys, terrain.z
    fx = (x - xs[0]) / (xs[1] - xs[0])
    fy = (y - ys[0]) / (ys[1] - ys[0])
    ix = np.clip(np.floor(fx).astype(int), 0, xs.size - 2)
    iy = np.clip(np.floor(fy).astype(int), 0, ys.size - 2)
    tx, ty = np.clip(fx - ix, 0, 1), np.clip(fy - iy, 0, 1)
    za, zb, zc, zd = z[iy, ix], z[iy, ix + 1], z[iy + 1, ix + 1], z[iy + 1, ix]
    lower = za + tx * (zb - za) + ty * (zc - zb)
    upper = za + ty * (zd - za) + tx * (zc - zd)
    out: np.ndarray = np.where(tx >= ty, lower, upper)
    return out


def record(name: str, seed: int | None, sets: list[str], cache: Path) -> dict[str, Any]:
    """The slip stage's input lines of one direct run, its records, the truth and the true map (cached)."""
    key = hashlib.sha1(json.dumps([name, seed, sorted(sets)]).encode()).hexdigest()[:12]
    path = cache / f"{name}-{seed}-{key}.pkl"
    if path.exists():
        with path.open("rb") as f:
            return pickle.load(f)
    from scenarios.runners.direct import simulate_run

    scn = _scenario(name, seed, sets)
    lines: list[tuple[str, Any]] = []
    configs: list[TravelConfig] = []
    original = OnboardSlip.step

    def step(self: OnboardSlip, phase: str, result: Any) -> Any:
        lines.append((phase, result))
        configs[:] = [self.config]
        return original(self, phase, result)

    OnboardSlip.step = step  # type: ignore[method-assign]
    try:
        run = simulate_run(scn)
    finally:
        OnboardSlip.step = original  # type: ignore[method-assign]
    try:
        rover = run.bench.world.truth.channel("rover")
        terrain = run.bench.world.terrain
        timeline = run.bench.timeline
    finally:
        run.bench.close()
    ref = [r for p, r in lines if p == "reference"]
    refmap, origin = reference_map(ref, TravelConfig())
    gxx, gyy = np.meshgrid(refmap.gx + origin[0], refmap.gy + origin[1], indexing="ij")
    data = {"name": name, "seed": scn.seed, "sets": sets, "lines": lines, "config": configs[0],
            "rover": rover, "timeline": timeline,
            "true_grid": mesh_height(terrain, gxx, gyy) - origin[2],
            "live_slip": np.array([r.slip.slip for r in run.records or []])}
    cache.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        pickle.dump(data, f)
    return data


def map_error_mm(grid: np.ndarray, truth: np.ndarray, nodes: np.ndarray) -> float:
    """RMS of grid - truth over ``nodes`` with the best-fit plane of the difference removed (mm)."""
    if nodes.sum() < 10:
        return float("nan")
    i, j = np.nonzero(nodes)
    d = (grid - truth)[nodes]
    a = np.c_[np.ones(i.size), i, j]
    coef, *_ = np.linalg.lstsq(a, d, rcond=None)
    return float(np.sqrt(np.mean((d - a @ coef) ** 2)) * 1e3)


def replay(data: dict[str, Any], config: TravelConfig) -> dict[str, Any]:
    """The onboard slip stage over the recorded lines: records, map snapshots and per-line wall times."""
    slip = OnboardSlip(config)
    moving = sum(p == "moving" for p, _ in data["lines"])
    marks = {max(1, round(f * moving)): f for f in SNAPSHOTS}
    snaps: dict[float, np.ndarray] = {}
    cost, fuse_cost, n = [], [], 0
    timed = _timed_fusion(fuse_cost)
    for phase, result in data["lines"]:
        t0 = time.process_time()
        slip.step(phase, result)
        if phase == "moving":
            cost.append(time.process_time() - t0)
            n += 1
            if n in marks and slip.stage is not None:
                snaps[marks[n]] = np.array(slip.stage.refmap.grid)
    slip.flush()
    timed.undo()
    stage = slip.stage
    assert stage is not None
    return {"records": slip.records, "snaps": snaps, "standing": np.array(stage.fusion.standing)
            if stage.fusion is not None else None, "cost_s": np.array(cost), "fuse_s": np.array(fuse_cost),
            "fusion": None if stage.fusion is None else stage.fusion.summary()}


class _timed_fusion:  # noqa: N801 (a patch, undone after the replay)
    """Times MapFusion.consider into a list while it lives."""

    def __init__(self, out: list[float]) -> None:
        self._orig = MapFusion.consider

        def consider(fusion: MapFusion, *args: Any) -> bool:
            t0 = time.process_time()
            ok = self._orig(fusion, *args)
            if ok:  # the lines the gate lets through: the others cost a few comparisons
                out.append(time.process_time() - t0)
            return ok
        MapFusion.consider = consider  # type: ignore[method-assign]

    def undo(self) -> None:
        """Put MapFusion.consider back."""
        MapFusion.consider = self._orig  # type: ignore[method-assign]


def metrics(data: dict[str, Any], out: dict[str, Any], config: TravelConfig) -> dict[str, Any]:
    """The scenario's slip and travel metrics of a replay."""
    from scenarios.judging.slip_metrics import slip_metrics

    m, _ = slip_metrics(out["records"], data["rover"], data["timeline"], config)
    keep = ("slip_rmse", "travel_rmse_mm", "warning_delay_s", "stuck_delay_s", "false_alarms",
            "alarm_clear_delay_s", "slip_sigma_coverage")
    return {k: m.get(k) for k in keep}


def compare(data: dict[str, Any], fusion: MapFusionConfig) -> dict[str, Any]:
    """Standing and fused replays of one recorded run, side by side."""
    base = data["config"]
    standing = replay(data, base)
    fused_cfg = dataclasses.replace(base, map_fusion=fusion)
    fused = replay(data, fused_cfg)
    live = data["live_slip"]
    rep = np.array([r.slip.slip for r in standing["records"]])
    same = bool(live.shape == rep.shape and np.allclose(live, rep, equal_nan=True, atol=1e-12))
    assert fused["standing"] is not None
    base_grid = fused["standing"]
    changed = np.isfinite(base_grid) & (fused["snaps"][1.0] != base_grid)
    truth = data["true_grid"]
    err = {f"{f:g}": {"standing": map_error_mm(base_grid, truth, changed),
                      "fused": map_error_mm(g, truth, changed)} for f, g in sorted(fused["snaps"].items())}
    return {"scenario": data["name"], "seed": int(data["seed"]), "sets": data["sets"],
            "replay_equals_live": same, "moving_lines": int(standing["cost_s"].size),
            "standing": metrics(data, standing, base), "fused": metrics(data, fused, fused_cfg),
            "map_error_mm": err, "nodes_changed": int(changed.sum()), "fusion": fused["fusion"],
            "cpu_ms_per_line": {"standing_median": _ms(np.median, standing["cost_s"]),
                                "fused_median": _ms(np.median, fused["cost_s"]),
                                "fusing_a_line_median": _ms(np.median, fused["fuse_s"]),
                                "fusing_a_line_max": _ms(np.max, fused["fuse_s"])}}


def _ms(stat: Any, seconds: np.ndarray) -> float:
    """A statistic of CPU seconds in ms (NaN for none)."""
    return float(stat(seconds) * 1e3) if seconds.size else float("nan")


def _fusion_config(items: list[str]) -> MapFusionConfig:
    """MapFusionConfig(enabled=True) with KEY=VALUE overrides (numbers)."""
    kw: dict[str, Any] = {"enabled": True}
    for item in items:
        k, v = item.split("=", 1)
        kw[k] = _value(v)
    return MapFusionConfig(**kw)


def _value(text: str) -> Any:
    """An override's value: an integer, a number or the text itself."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def main() -> None:
    """Record (or read from the cache) each scenario's run and print the comparison as JSON lines."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="+")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--set", action="append", default=[], dest="sets", metavar="KEY=VALUE")
    ap.add_argument("--fusion", nargs="*", default=[], metavar="KEY=VALUE")
    ap.add_argument("--cache", type=Path, default=CACHE)
    args = ap.parse_args()
    for name in args.scenarios:
        data = record(name, args.seed, args.sets, args.cache)
        print(json.dumps(compare(data, _fusion_config(args.fusion))), flush=True)


if __name__ == "__main__":
    main()
