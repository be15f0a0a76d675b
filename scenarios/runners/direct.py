"""Direct mode: the estimator called in-process with the decoded samples, no ports (fast sweeps)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from estimator.mapping.odometry import OdometryConfig
from estimator.mapping.pipeline import LineResult, Pipeline, PipelineConfig
from estimator.slip.refine import StreamRefiner, refine_config
from scenarios.format.schema import Scenario
from scenarios.judging.judge import judge, lines_in_phase
from scenarios.runners.setup_world import Bench, build_bench, drive_schedule


def pipeline_config(scn: Scenario) -> PipelineConfig:
    """The onboard pipeline's configuration from the scenario's [estimator] options."""
    opts = scn.estimator
    return PipelineConfig(odometry=OdometryConfig(mode=opts.odometry), average_attitude=opts.average_attitude,
                          attitude_change_threshold_deg=opts.attitude_change_threshold_deg)


def refiner_of(scn: Scenario) -> StreamRefiner | None:
    """The scan-refined attitude stage when the scenario's [estimator] refine_attitude is true."""
    opts = scn.estimator
    if not opts.refine_attitude:
        return None
    return StreamRefiner(refine_config(opts.attitude_sigma_deg, opts.average_standing))


def simulate(scn: Scenario) -> tuple[Bench, list[LineResult], dict]:
    """Run the whole timeline, feeding every sample to the pipeline; returns bench, results, timing."""
    bench = build_bench(scn)
    pipeline = Pipeline(pipeline_config(scn))
    refiner = refiner_of(scn)
    results: list[LineResult] = []
    phase = bench.timeline.phase

    def collect() -> None:
        for r in pipeline.drain_results():
            results.append(r if refiner is None else refiner.add(phase(r.t_s), r))
    world, end_s = bench.world, bench.timeline.move_end_s
    wall_sim = wall_est = 0.0
    try:
        while world.clock.t_s < end_s - 0.5 * world.dt_s:
            t0 = time.perf_counter()
            drive_schedule(bench)
            world.step()
            t1 = time.perf_counter()
            for sample in world.drain():
                pipeline.add(sample)
            collect()
            wall_est += time.perf_counter() - t1
            wall_sim += t1 - t0
        pipeline.flush()
        collect()
    except BaseException:
        bench.close()
        raise
    timing = {"sim_s": world.clock.t_s, "wall_world_s": wall_sim, "wall_estimator_s": wall_est,
              "pipeline_stats": dict(pipeline.stats)}
    if refiner is not None:
        timing["attitude_refinement"] = refiner.summary()
    return bench, results, timing


def run(scn: Scenario, out_dir: Path, *, speed: float = 1.0) -> dict:
    """Run a scenario in direct mode and judge it; ``speed`` is ignored (as fast as possible)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    bench, results, timing = simulate(scn)
    try:
        lrf_t = bench.world.truth.channel("lrf")["t"]
        extra, slip_arrays = {}, {}
        if scn.estimator.slip:
            from scenarios.judging.slip_metrics import slip_stage

            extra, slip_arrays, results = slip_stage(scn, results, bench.world.truth, bench.timeline)
        judged = judge(results, bench.world.truth, bench.timeline,
                       lines_emitted_moving=lines_in_phase(lrf_t, bench.timeline),
                       average_standing=scn.estimator.average_standing)
        metrics, arrays = {**judged.metrics, **extra}, {**judged.arrays, **slip_arrays}
        wall = time.perf_counter() - t0
        metrics.update(sim_s=timing["sim_s"], wall_s=wall,
                       real_time_factor=timing["sim_s"] / wall if wall > 0 else float("nan"))
        outputs = save_outputs(out_dir, arrays, bench)
    finally:
        bench.close()
    return {"metrics": metrics, "outputs": outputs}


def save_outputs(out_dir: Path, arrays: dict, bench: Bench) -> dict:
    """Write the reconstruction and the truth log; return where they went."""
    recon = out_dir / "reconstruction.npz"
    np.savez_compressed(recon, **arrays)
    truth = bench.world.truth.save_npz(out_dir / "truth.npz")
    return {"reconstruction": str(recon), "truth": str(truth)}
