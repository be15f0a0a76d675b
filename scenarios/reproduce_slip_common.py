"""Shared by the section-5 reproductions: one slip_ramp run on the real bench (PyBullet rays)."""

from __future__ import annotations

import dataclasses

from scenarios.judge import split_phases
from scenarios.loader import load_scenario
from scenarios.runner_direct import simulate


def bench_lines(duration_s: float | None = None, seed_offset: int = 0):
    """Standing and moving LineResults, the rover truth and the timeline of a slip_ramp run."""
    scn = load_scenario("slip_ramp", mode="direct")
    scn = scn.with_overrides(seed=scn.seed + seed_offset)
    if duration_s is not None:
        scn = dataclasses.replace(scn, duration_s=duration_s)
    bench, results, _ = simulate(scn)
    try:
        rover, tl = bench.world.truth.channel("rover"), bench.timeline
    finally:
        bench.close()
    ref, moving = split_phases(results, tl)
    return ref, moving, rover, tl
