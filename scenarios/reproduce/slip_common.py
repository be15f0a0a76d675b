"""Shared by the section-5 reproductions: runs on the real bench (PyBullet rays).

``bench_lines`` is one slip_ramp run; ``fixed_tilt_run`` is the Figure 13/15 setting: undulating
terrain, the standing reference sweep, then the rover driving with no slip with the LRF held at
one tilt angle, the attitude varying with the terrain and a +-1 deg sensor error per line.
``terrain_map`` turns the bench terrain itself into a reference map: the map a perfect standing
sweep would give, so that a travel error can be split between the map and the matcher.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from bench.terrain.heightfield import Terrain
from estimator.slip.reference.refmap import ReferenceMap, RefMapConfig
from scenarios.format.loader import load_scenario
from scenarios.format.schema import AttitudeErrorConfig, SlipConfig, TiltConfig
from scenarios.judging.judge import split_phases
from scenarios.judging.line_travel import line_errors_mm, standing_base
from scenarios.runners.direct import simulate


def bench_lines(duration_s: float | None = None, seed_offset: int = 0):
    """Standing and moving LineResults, the rover truth and the timeline of a slip_ramp run."""
    scn = load_scenario("slip_ramp", mode="direct")
    scn = scn.with_overrides(seed=scn.seed + seed_offset)
    if duration_s is not None:
        scn = dataclasses.replace(scn, duration_s=duration_s)
    return _run(scn)[:4]


class TiltRun(NamedTuple):
    """One fixed-tilt bench run: standing and moving LineResults, rover truth and the terrain."""

    ref: list
    moving: list
    rover: dict
    terrain: Terrain


def _run(scn):
    """Simulate a scenario; standing and moving LineResults, rover truth, timeline and the terrain."""
    bench, results, _ = simulate(scn)
    try:
        rover, tl, terrain = bench.world.truth.channel("rover"), bench.timeline, bench.world.terrain
    finally:
        bench.close()
    ref, moving = split_phases(results, tl)
    return ref, moving, rover, tl, terrain


def fixed_tilt_run(tilt_deg: float, moving_s: float, seed: int, attitude_error_deg: float = 1.0,
                   lrf_preset: str = "ideal") -> TiltRun:
    """Reference sweep, then no-slip driving at a held tilt, with the rover truth and the terrain.

    ``lrf_preset``: the LRF's error preset (``ideal``: slip_ramp's 3 mm, the Figure 15 set-up).
    """
    scn = load_scenario("slip_ramp", mode="direct")
    att = AttitudeErrorConfig(mode="uniform", bound_deg=attitude_error_deg, axes="both", per_line=True) \
        if attitude_error_deg > 0 else AttitudeErrorConfig()
    scn = dataclasses.replace(
        scn.with_overrides(seed=seed), duration_s=moving_s, slip=SlipConfig(()),
        tilt=TiltConfig(reference="sweep", plan="hold", start_deg=tilt_deg, end_deg=tilt_deg),
        attitude_error=att, lrf=dataclasses.replace(scn.lrf, preset=lrf_preset))
    ref, moving, rover, _, terrain = _run(scn)
    return TiltRun(ref, moving, rover, terrain)


def terrain_map(run: TiltRun, reach_m: float = 7.0) -> ReferenceMap:
    """The bench terrain's own grid rows ahead of the standing rover as a reference map (its frame).

    Noise-free and complete (no occlusion), no smoothing: what a perfect standing sweep would give.
    """
    ter, base = run.terrain, standing_base(run.ref, run.rover)
    rows = np.flatnonzero((ter.ys > base["y"] - 0.5) & (ter.ys < base["y"] + reach_m))
    lines = [np.c_[ter.xs - base["x"], np.full(ter.xs.size, ter.ys[i] - base["y"]), ter.z[i] - base["z"]]
             for i in rows]
    cfg = RefMapConfig(smooth_points=1, occlusion_gap_ratio=0, grid_smooth_m=(0.0, 0.0),
                       max_gap_y_m=2.5 * ter.resolution_m, limit_m=reach_m + 1.0)
    return ReferenceMap.from_lines(lines, cfg)


def bench_travel_errors_mm(matchers: dict, run: TiltRun, prior_off_m: float = 0.0,
                           refmap: ReferenceMap | None = None) -> dict[str, np.ndarray]:
    """Per-line travel error d_est - d_true (mm; NaN: flagged) of each matcher on a run, prior from the truth
    (scenarios.judging.line_travel); ``refmap`` replaces the map of the standing sweep."""
    return line_errors_mm(matchers, run.ref, run.moving, run.rover, prior_off_m, refmap)[0]
