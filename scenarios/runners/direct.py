"""Direct mode: the onboard app in-process, over in-process devices fed by the world (no ports, fast).

The same ``OnboardApp`` as ``rover-onboard`` (its controller plays the tilt and drive plan, its
pipeline, attitude refinement and slip stage process the lines) runs here against the devices of
``scenarios.runners.in_process``: decoded samples straight from the world, commands straight to the
bench's tilt motor and drive. The run is judged on the controller's own phases, as in HIL mode.

Telemetry is off unless destinations are named (``telemetry_to``; ``rover-bench run --mode direct``
names its recorder, and ``--telemetry-to HOST:PORT`` more): a direct run (tests, campaigns, benchmarks)
sends no packet to a fixed port that another tool may be listening on, and never opens a command port.
Given the run's ``link``, the simulator's truth goes to the recording as the world steps.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from bench.truth import TruthLog
from estimator.errors import ConfigError, DeviceTimeout, DiskFullError, is_disk_full
from estimator.mapping.pipeline import LineResult
from estimator.onboard.app import OnboardApp
from estimator.onboard.config import OnboardConfig, config_from_dict
from estimator.onboard.results import OnboardOutput
from estimator.slip.travel import TravelRecord
from firmware_sim.fault_plan import FaultPlan
from scenarios.format.onboard import timeline_of_phases
from scenarios.format.schema import Scenario
from scenarios.format.timeline import timeline_of
from scenarios.judging.npz_stream import Rows, write_npz
from scenarios.judging.onboard_run import judge_onboard
from scenarios.registry import Runner
from scenarios.runners import stopping
from scenarios.runners.in_process import InProcessDevices
from scenarios.runners.link import RunLink, truth_since
from scenarios.runners.onboard_plan import estimator_table, plan_table, slip_tables
from scenarios.runners.setup_world import Bench, build_bench

PLAN_SLACK_S = 30.0
"""Simulated seconds the plan may run past the scenario's nominal end before the run is refused."""


@dataclass
class DirectRun:
    """A finished direct-mode run: the bench (timeline = the controller's phases) and the onboard's output."""

    bench: Bench
    timing: dict
    output: OnboardOutput
    """What the onboard produced, as the judging step reads it (the same as HIL mode's output folder)."""
    fault_plan: FaultPlan
    """The run's world faults as placed and what they did (its ``report()``; empty without faults)."""

    @property
    def results(self) -> list[LineResult]:
        """The processed lines of the reference and moving sweeps, in time order per phase."""
        return self.output.results

    @property
    def records(self) -> list[TravelRecord] | None:
        """The onboard slip stage's records (None when the scenario does not run it)."""
        return self.output.records

    @property
    def onboard(self) -> dict:
        """The onboard app's summary (lines lost, stopped by, phases, ...; ``telemetry``: None when off)."""
        return self.output.summary


def telemetry_table(telemetry_to: Sequence[str]) -> dict:
    """Direct mode's onboard [telemetry]: off, or downlink to exactly these 'host:port' (no command port)."""
    if not telemetry_to:
        return {"enabled": False}
    return {"enabled": True, "send_to": list(telemetry_to), "key_file": "", "key_env": ""}


def onboard_config(scn: Scenario, wheels: tuple[str, ...], output_dir: str = ".",
                   telemetry_to: Sequence[str] = (),
                   extra: Mapping[str, Mapping] | None = None) -> OnboardConfig:
    """The onboard config of a scenario in direct mode: HIL's tables, in-process devices; ``extra``: onboard
    tables the scenario format has no key for (a benchmark's option, e.g. ``[tilt_schedule]``), added as
    they are (validated with the rest)."""
    tables = {"lrf": {"url": "in-process://lrf"},
              "can": {"interface": "virtual", "channel": "in-process", "wheels": list(wheels)},
              "plan": plan_table(scn), "estimator": estimator_table(scn), **slip_tables(scn),
              "telemetry": telemetry_table(telemetry_to), "output": {"dir": output_dir}, **(extra or {})}
    return config_from_dict(tables, f"{scn.name} (direct mode)")


def world_fault_plan(scn: Scenario) -> FaultPlan:
    """The plan of a scenario's world faults (direct mode runs no device or link: the schema refuses
    those faults outside HIL mode), seeded as HIL mode's, armed at the onboard's first command."""
    return FaultPlan(scn.faults_for("world"), seed=scn.seed_for("faults"))


def _play(app: OnboardApp, devices: InProcessDevices, limit_s: float,
          on_step: Callable[[float], None] | None = None, reference_s: float = 0.0) -> dict:
    """Step the world and the app in turn until the plan is done and its last lines are in; ``on_step``
    gets the simulated time after each world step; ``reference_s`` more for each new reference sweep."""
    world = devices.world
    wall_sim = wall_est = 0.0
    app.begin()
    while not (app.controller.done and app.last_lines_in()):
        stopping.check()  # a signal stops the run between two steps
        if world.clock.t_s > limit_s + app.controller.references * reference_s:
            raise DeviceTimeout(f"the onboard plan had not ended at t={world.clock.t_s:.1f} s "
                                f"(phase {app.controller.phase!r}; limit {limit_s:.1f} s)")
        t0 = time.perf_counter()
        world.step()
        devices.route(world.drain())
        if on_step is not None:
            on_step(world.clock.t_s)
        t1 = time.perf_counter()
        app.step()
        if app.answers_slip:  # the plan answers the slip stage (tilt schedule, resweep): the world waits
            app.catch_up()
        wall_est += time.perf_counter() - t1
        wall_sim += t1 - t0
    t1 = time.perf_counter()
    app.flush()
    wall_est += time.perf_counter() - t1
    return {"sim_s": world.clock.t_s, "wall_world_s": wall_sim, "wall_estimator_s": wall_est,
            "pipeline_stats": dict(app.pipeline.stats)}


def simulate_run(scn: Scenario, telemetry_to: Sequence[str] = (), onboard_dir: Path | None = None,
                 link: RunLink | None = None,
                 onboard_tables: Mapping[str, Mapping] | None = None) -> DirectRun:
    """Run a scenario's plan with the onboard app in-process; the bench is left open for judging.

    ``telemetry_to``: 'host:port' destinations of the onboard's telemetry (none: no telemetry); its
    OUT/endpoints.json goes to ``onboard_dir``. ``link``: a run's recorder, fed the simulator's truth and
    the progress as the world steps. ``onboard_tables``: onboard config tables beside the scenario's
    (``onboard_config``'s ``extra``).
    """
    if telemetry_to and onboard_dir is None:
        raise ConfigError("direct mode: telemetry destinations need an onboard output folder")
    bench = build_bench(scn)
    try:
        devices = InProcessDevices(bench)
        plan = world_fault_plan(scn)
        if plan:
            bench.world.faults = plan
            devices.tilt.on_first_command = plan.arm
        cfg = onboard_config(scn, devices.wheels(bench), str(onboard_dir or "."), telemetry_to,
                             onboard_tables)
        app = OnboardApp(cfg, devices.lrf, devices.can)
        app.open_ground()
        tl = timeline_of(scn)
        end_s = tl.move_end_s
        feed = None if link is None else (
            lambda t: link.feed(t, lambda t0: truth_since(bench.world.truth, t0), end_s))
        try:
            timing = _play(app, devices, end_s + PLAN_SLACK_S, feed, tl.move_start_s)
        finally:
            app.close_ground()
        bench.timeline = timeline_of_phases(app.controller.intervals)
    except BaseException:
        bench.close()
        raise
    refined = app.refinement_summary()
    if refined is not None:
        timing["attitude_refinement"] = refined
    records = None if app.slip is None else app.slip.records
    summary = {"telemetry": None, **app.summary()}
    return DirectRun(bench, timing, OnboardOutput(summary, app.collector.rows, records), plan)


def simulate(scn: Scenario) -> tuple[Bench, list[LineResult], dict]:
    """Run a scenario in direct mode: the bench (left open), the sweeps' line results and the timing."""
    run_ = simulate_run(scn)
    return run_.bench, run_.results, run_.timing


def run(scn: Scenario, out_dir: Path, *, speed: float = 1.0, telemetry_to: Sequence[str] = (),
        link: RunLink | None = None) -> dict:
    """Run a scenario in direct mode and judge it; ``speed`` is ignored (as fast as possible).

    ``telemetry_to``: where the onboard sends its telemetry ('host:port'; none by default); ``link``: the
    run's recorder (``rover-bench run``), which then also records the simulator's truth."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if link is not None:
        link.recorder.metadata("run", {"scenario": scn.name, "mode": "direct", "seed": scn.seed})
    direct = simulate_run(scn, telemetry_to, out_dir / "onboard", link)
    bench = direct.bench
    try:
        judged = judge_onboard(scn, direct.output, bench.world.truth)
        metrics, arrays = dict(judged.metrics), dict(judged.arrays)
        wall = time.perf_counter() - t0
        sim_s = direct.timing["sim_s"]
        metrics.update(sim_s=sim_s, wall_s=wall, real_time_factor=sim_s / wall if wall > 0 else float("nan"))
        outputs = save_outputs(out_dir, arrays, bench)
    finally:
        bench.close()
    faults = direct.fault_plan.report()
    return {"metrics": metrics, "outputs": outputs, **({"faults": faults} if faults else {})}


def save_outputs(out_dir: Path, arrays: dict, bench: Bench) -> dict:
    """Write the reconstruction and the truth log; return where they went (a file the disk had no room
    for is removed, and DiskFullError names it). Both are written a block at a time (the judge's moving
    scan as its Rows, the truth a spilled chunk at a time): what np.savez_compressed and TruthLog.save_npz
    would write, without a long run's whole truth or scan in memory."""
    recon = _saved(out_dir / "reconstruction.npz", lambda path: write_npz(path, arrays, compress=True))
    truth = _saved(out_dir / "truth.npz", lambda path: write_npz(path, truth_rows(bench.world.truth)))
    return {"reconstruction": str(recon), "truth": str(truth)}


def truth_rows(truth: TruthLog) -> dict[str, Rows]:
    """Every channel of a truth log as ``channel/value`` -> Rows, read a chunk (and one value) at a time."""
    def rows(name: str, key: str) -> Rows:
        return Rows(lambda: (truth.chunk(name, k, [key])[key] for k in range(truth.chunk_count(name))))
    return {f"{name}/{key}": rows(name, key) for name in truth.names for key in truth.value_names(name)}


def _saved(path: Path, save: Callable[[Path], object]) -> Path:
    """``save(path)``; on a failed write the partial file is removed (DiskFullError for a full disk)."""
    try:
        save(path)
    except OSError as exc:
        path.unlink(missing_ok=True)
        if is_disk_full(exc) and not isinstance(exc, DiskFullError):
            raise DiskFullError.of(exc, path) from exc
        raise
    return path


RUNNER = Runner(run, link=True, telemetry_to=True)
"""Direct mode as registered (scenarios.registry.RUNNERS): takes the recorder and telemetry destinations."""
