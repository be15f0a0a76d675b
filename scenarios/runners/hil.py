"""HIL mode: the same world as direct mode behind the real wire protocols, the onboard program as its
own process; its output folder read back a shard at a time (scenarios.judging.onboard_lines) and judged
against the truth by the judging step of both modes (scenarios.judging.onboard_run). The end of a run
(judging, the reconstruction and truth.npz written) reads the truth's spilled chunks and the onboard's
shards block by block: its memory does not grow with the drive's length.

Faults: the scenario's ``[[faults]]`` are one FaultPlan the devices ask, armed at the onboard's first
command; each begin and end goes into the recording (metadata ``fault_edge NNN``) and the plan's report
into result.json (``faults``). A run whose onboard exits non-zero is an error, unless the scenario has a
criterion on ``onboard_exit_code``: then that exit is judged like any metric (a fault scenario may expect
exit 3 with the true cause), the metrics the shortened run lacks named in ``metrics_unavailable``."""

from __future__ import annotations

import json
import shutil
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.hil.backends import DRAWS_ORIGIN_LINES, BenchAmu, BenchLrf, BenchTilt, BenchWheels, MovingSchedule
from bench.hil.lockstep import ReplyGate
from bench.hil.onboard_config import onboard_tables, to_toml
from bench.hil.onboard_process import ONBOARD_COMMAND, OnboardProcess
from bench.hil.pacing import PaceConfig, PacedLoop
from bench.rover.dims import WHEEL_NAMES
from estimator.errors import ConfigError, RoverError
from estimator.onboard.config import PlanConfig
from estimator.onboard.results import OnboardOutput, load_summary
from firmware_sim.devices import Backends, DeviceSet, DeviceSetConfig
from firmware_sim.fault_plan import FaultPlan
from scenarios.format.schema import Scenario
from scenarios.judging.fault_metrics import BenchFaults, fault_metrics
from scenarios.judging.onboard_lines import read_failed, read_output_sharded
from scenarios.judging.onboard_run import judge_onboard
from scenarios.registry import Runner
from scenarios.runners import stopping
from scenarios.runners.direct import save_outputs
from scenarios.runners.link import KEY_FILE, RunLink, truth_since, write_key
from scenarios.runners.onboard_plan import estimator_table, plan_table, slip_tables
from scenarios.runners.reply_shadow import ReplyShadow
from scenarios.runners.setup_world import Bench, attitude_error, build_bench


class OnboardRunError(RoverError):
    """The onboard program did not complete its plan: stopped by a signal, timed out, or failed."""


SIM_MARGIN_S = 60.0
"""Simulated seconds past the scenario's planned end by which the onboard must have ended its plan."""
TRUTH_CHUNKS = "truth_chunks"
"""Folder of the run where the truth log spills while the world runs (joined into truth.npz at the end)."""
WALL_MARGIN_S = 120.0
"""Wall seconds of slack on top of the run's expected wall time before the runner gives up."""
WALL_SLACK = 1.5
"""How far behind its pace a loaded host's world may fall before the runner gives up (an hour's drive
whose world ran 19 % behind the wall clock at load 15-25 hit a budget of its expected time + 120 s)."""
FAULT_EDGE = "fault_edge"
"""Name of the recording's metadata records of the fault edges (``fault_edge 000``, ``fault_edge 001``...)."""
FAULTS_FILE = "faults.json"
"""OUT/faults.json: the bench's fault log of a run with faults (written also when the run fails)."""
EXIT_METRIC = "onboard_exit_code"
"""A scenario with a criterion on this metric has its onboard's exit judged instead of refused."""


class HilRig:
    """A scenario's bench with its devices on ports (the 'devices' command and the HIL runner).

    Live from power-on: the world runs from the first pass of the loop; the rover stands until its
    wheels are commanded, and the scenario's moving schedules (slip, push) start when they are. With
    ``lockstep`` the world waits for the onboard instead (bench/hil/lockstep.py): at t = 0 until its first
    command, and for each reply its plan owes a tilt status (``lockstep_of``: a run without faults or
    ground commands).
    """

    def __init__(self, scn: Scenario, run_dir: Path, speed: float = 1.0, lrf_tcp_port: int = 0,
                 record_lines: bool = True, truth_records: int | None = None,
                 pty_dir: Path | None = None, lockstep: bool = False) -> None:
        self.scn = scn
        self.run_dir = Path(run_dir)
        self.bench: Bench = build_bench(scn)
        world = self.bench.world
        self._truth_dir = self.run_dir / TRUTH_CHUNKS
        shutil.rmtree(self._truth_dir, ignore_errors=True)  # a killed run's chunks are not this run's truth
        if truth_records is None:
            world.truth.spill_to(self._truth_dir)
        else:
            world.truth.bound(truth_records)
        self.lock = threading.RLock()
        self.lrf = BenchLrf(world, self.lock)
        self.tilt = BenchTilt(world, self.bench.tilt, self.lock)
        self.moving = MovingSchedule(world, self.bench.timeline.move_start_s)
        self.wheels_backend = BenchWheels(world, self.lock, on_drive=self.moving.start)
        self.amu = BenchAmu(world, attitude_error(scn), self.lock)
        self.tilt.on_first_command = self._plan_started
        self.fault_plan = FaultPlan(scn.faults, seed=scn.seed_for("faults"))
        """The run's scheduled faults (every target: the devices ask it, the world's faults too)."""
        self.fault_edges: list[dict] = []
        """Every begin and end in order, with the host time it was ticked at (``n``: its number)."""
        self.fault_begin_monotonic_s: dict[int, float] = {}
        """Host monotonic time the loop ticked each fault's begin (the onboard's clock runs on it too)."""
        self.fault_plan.listeners.append(self._fault_edge)
        if scn.faults_for("world"):
            world.faults = self.fault_plan  # the world applies its faults (bench.world_faults)
        backends = Backends(lrf=self.lrf, amu=self.amu,
                            tilt=self.tilt, wheels=self.wheels_backend)
        self.devices = DeviceSet(self.run_dir, backends, DeviceSetConfig(lrf_tcp_port=lrf_tcp_port), pty_dir,
                                 fault_plan=self.fault_plan)
        self.gate: ReplyGate | None = None
        if lockstep:
            shadow = ReplyShadow(PlanConfig(**plan_table(scn)), len(self.wheels()))
            self.gate = ReplyGate(shadow, time.monotonic, ready=self.devices.lrf.streaming)
            self.devices.bus.attach(self.gate)
        self.loop = PacedLoop(world, self.lrf, self.devices, self.lock, time.monotonic, time.sleep,
                              PaceConfig(speed=speed, record_lines=record_lines), self.gate)
        self.endpoints: dict[str, str] = {}
        self.on_fault_edge: list[Callable[[dict], None]] = []
        """Callbacks for each fault edge (the recording), after the rig noted its host time."""

    def _plan_started(self, t_s: float) -> None:
        """The onboard's first command: the sensors' keyed draws count from the next line at a multiple
        of 0.1 s, so a run's noise does not depend on how long the onboard took to start (the world ran
        meanwhile) and line k of the plan has a direct run's errors; the scheduled faults are placed
        from this simulated time on."""
        self.amu.restart_errors(self.bench.lrf.reseed(DRAWS_ORIGIN_LINES))
        self.fault_plan.arm(t_s)

    def _fault_edge(self, edge: dict) -> None:
        """A fault began or ended (the plan's tick, on the loop's thread): its host time, the callbacks."""
        now = time.monotonic()
        if edge["edge"] == "begin":
            self.fault_begin_monotonic_s[int(edge["index"])] = now
        entry = {**edge, "n": len(self.fault_edges), "monotonic_s": round(now, 6)}
        self.fault_edges.append(entry)
        for callback in self.on_fault_edge:
            callback(entry)

    def bench_faults(self) -> BenchFaults:
        """What the bench knows of the run's faults (its log, its host times, the scans it emitted)."""
        emitted = getattr(self.devices.lrf, "scans_emitted", None)
        source = "ScipSensor.scans_emitted" if isinstance(emitted, int) else ""
        if not isinstance(emitted, int):
            emitted, source = None, ""
        return BenchFaults(self.fault_plan.report(), dict(self.fault_begin_monotonic_s), emitted, source)

    def start(self) -> dict[str, str]:
        """Open the ports; returns the endpoints."""
        try:
            self.endpoints = self.devices.start()
        except Exception:
            self.close()
            raise
        return self.endpoints

    def wheels(self) -> tuple[str, ...]:
        """Names of the fitted wheels, in the project's order."""
        return tuple(w for w in WHEEL_NAMES if w in self.bench.world.config.build.wheels)

    def close(self) -> None:
        """Stop the devices, release the world, remove the truth's spilled chunks (idempotent)."""
        self.devices.stop()
        self.bench.close()
        shutil.rmtree(self._truth_dir, ignore_errors=True)


def run(scn: Scenario, out_dir: Path, *, speed: float = 1.0, link: RunLink | None = None,
        attitude: str = "can", onboard_command: Sequence[str] = ONBOARD_COMMAND) -> dict:
    """Run a scenario in HIL mode and judge it exactly like the direct runner (``link``: the recording).

    ``attitude``: the onboard reads the AMU as CAN frames ("can") or as its serial text line ("serial").
    ``onboard_command``: what starts the onboard program (a benchmark's wrapper in place of rover-onboard).
    """
    out_dir = Path(out_dir)
    if scn.commands and link is None:
        raise ConfigError(f"{scn.name}: [[commands]] are sent through the run's link (rover-bench run gives "
                          "every run one); this run has none")
    onboard_dir = out_dir / "onboard"
    onboard_dir.mkdir(parents=True, exist_ok=True)
    t_wall0 = time.perf_counter()
    rig = HilRig(scn, out_dir, speed, lockstep=lockstep_of(scn, attitude))
    try:
        rig.devices.tap = link.raw if link is not None else None
        if link is not None:
            rig.on_fault_edge.append(lambda edge: record_fault_edge(link, edge))
            link.use_faults(rig.fault_plan, lambda: rig.bench.world.clock.t_s, speed)  # its link faults
            link.use_commands(scn.commands, lambda: rig.bench.world.clock.t_s,  # at_s from the faults' origin
                              lambda: rig.fault_plan.origin_s, speed)
        rig.start()
        timing, ended = _run_onboard(rig, onboard_dir, speed, link, attitude, onboard_command)
        if link is not None:
            link.progress("judging", rig.bench.world.clock.t_s, rig.bench.timeline.move_end_s)
        metrics, arrays = _judge(rig, onboard_dir, ended)
        if link is not None:
            metrics.update(link.command_metrics())  # the scheduled commands and their replies
        wall = time.perf_counter() - t_wall0
        sim_s = rig.bench.world.clock.t_s
        metrics.update(timing, sim_s=sim_s, wall_s=wall, speed=speed, attitude_interface=attitude,
                       real_time_factor=sim_s / wall if wall > 0 else float("nan"))
        outputs = save_outputs(out_dir, arrays, rig.bench)
        outputs["onboard"] = str(onboard_dir)
        faults = rig.fault_plan.report()
        if link is not None and faults:
            link.recorder.metadata("faults", {"report": json.dumps(faults)})
        if faults:
            outputs["faults"] = str(out_dir / FAULTS_FILE)
    finally:
        try:
            if scn.faults:  # the bench's fault log, also when the run ends in an error
                (out_dir / FAULTS_FILE).write_text(json.dumps(rig.fault_plan.report(), indent=1) + "\n",
                                                   encoding="utf-8")
        finally:
            rig.close()
    return {"metrics": metrics, "outputs": outputs, "faults": faults}


def record_fault_edge(link: RunLink, edge: dict) -> None:
    """One fault edge as a bench-only metadata record of the recording (``fault_edge NNN``, in order):
    its simulated time ``t_s``, ``edge`` (begin/end), ``fault`` (target.kind), the fault's fields and the
    host's ``monotonic_s``; values as JSON text (a string as itself)."""
    values = {k: v if isinstance(v, str) else json.dumps(v) for k, v in edge.items()}
    link.recorder.metadata(f"{FAULT_EDGE} {edge['n']:03d}", values)


def telemetry_table(onboard_dir: Path, link: RunLink | None) -> dict:
    """The onboard's [telemetry] table: downlink to the run's recorder (and ground tools), a per-run key."""
    if link is None:
        return {"telemetry": {"enabled": False}}
    key = link.use_key_file(link.key_file or write_key(onboard_dir / KEY_FILE))  # the recorder verifies
    return {"telemetry": {"send_to": link.onboard_send_to, "command_port": 0, "key_file": str(key)}}


def write_onboard_config(rig: HilRig, onboard_dir: Path, link: RunLink | None = None,
                         attitude: str = "can") -> Path:
    """The onboard config for the rig's ports and the scenario's plan; returns its path."""
    extra = {**slip_tables(rig.scn), **telemetry_table(onboard_dir, link)}
    tables = onboard_tables(rig.endpoints, onboard_dir, wheels=rig.wheels(), plan=plan_table(rig.scn),
                            estimator=estimator_table(rig.scn), attitude=attitude, extra=extra)
    config_path = onboard_dir / "onboard.toml"
    config_path.write_text(to_toml(tables), encoding="utf-8")
    return config_path


def _run_onboard(rig: HilRig, onboard_dir: Path, speed: float, link: RunLink | None = None,
                 attitude: str = "can", onboard_command: Sequence[str] = ONBOARD_COMMAND,
                 ) -> tuple[dict, OnboardEnd]:
    """Start the onboard on the rig's ports; tick the world until it exits by itself (or time runs out)."""
    config_path = write_onboard_config(rig, onboard_dir, link, attitude)
    if link is not None:
        link.recorder.metadata("onboard_config", {"text": config_path.read_text(encoding="utf-8")})
        link.recorder.metadata("run", {"scenario": rig.scn.name, "mode": "hil", "seed": rig.scn.seed})
        link.watch(lambda: rig.bench.world.clock.t_s, lambda t0: _truth_since(rig, t0),
                   rig.bench.timeline.move_end_s)
    proc = OnboardProcess(config_path, onboard_dir / "onboard.log", onboard_command)
    budget_s = rig.bench.timeline.move_end_s + SIM_MARGIN_S
    try:
        proc.start()
        stats = rig.loop.run(lambda: not proc.running() or _past_plan(rig, budget_s) or stopping.requested(),
                             timeout_wall_s=WALL_SLACK * budget_s / min(speed, 1.0) + WALL_MARGIN_S)
        stopping.check()  # a signal: the onboard is stopped by its pid below, the rig closed by run()
        if stats.ended_by == "done" and proc.running():
            stats.ended_by = "sim_limit"
        code = proc.stop()
    finally:
        proc.close()
        if link is not None:
            link.stop_watch()
    emitted = np.array(sorted(stats.line_wall_s.items()), dtype=float).reshape(-1, 2)
    np.savez_compressed(onboard_dir / "emitted.npz", times=emitted)
    ended = _check_onboard_ended(proc, code, stats.ended_by, rig.bench.world.clock.t_s, onboard_dir,
                                 judged=exit_judged(rig.scn))
    timing = {"physics_steps": stats.steps, "max_lag_s": stats.max_lag_s, "loop_passes": stats.passes,
              "drive_start_s": rig.wheels_backend.drive_start_s,
              **(rig.gate.report() if rig.gate is not None else {})}
    return timing, ended


def lockstep_of(scn: Scenario, attitude: str = "can") -> bool:
    """True when the world waits for the onboard (bench/hil/lockstep.py): a run without scheduled faults
    or ground commands, whose replies the bench's copy of the plan knows (a fault may cost the onboard a
    status or a command, a ground command changes its plan), with the AMU on the CAN bus (on its serial
    port the onboard waits for a text line before its first command, which a world standing at t = 0 never
    sends)."""
    return not scn.faults and not scn.commands and attitude == "can"


def _past_plan(rig: HilRig, budget_s: float) -> bool:
    """True once the world has run ``budget_s`` of simulated time since the onboard's first command
    (its start-up, however long, does not count: the plan begins with that command)."""
    first = rig.tilt.first_command_s
    return first is not None and rig.bench.world.clock.t_s - first > budget_s


@dataclass(frozen=True)
class OnboardEnd:
    """How the onboard ended: its exit code, why it stopped (its summary), its failure, and the problem
    that refuses the run when its exit is not judged (empty: a complete run)."""

    code: int | None
    stopped_by: str = ""
    failure: str = ""
    problem: str = ""

    def metrics(self) -> dict:
        """onboard_exit_code, onboard_stopped_by, onboard_failure."""
        return {"onboard_exit_code": float("nan") if self.code is None else self.code,
                "onboard_stopped_by": self.stopped_by, "onboard_failure": self.failure}


def exit_judged(scn: Scenario) -> bool:
    """True when the scenario judges the onboard's exit (a criterion on onboard_exit_code)."""
    return any(c.metric == EXIT_METRIC for c in scn.criteria)


def _check_onboard_ended(proc: OnboardProcess, code: int | None, ended_by: str, sim_s: float,
                         onboard_dir: Path, judged: bool = False) -> OnboardEnd:
    """How the onboard ended; OnboardRunError on a timeout, and unless ``judged``, on any end but exit 0
    by itself with a summary of a complete plan."""
    log_tail = proc.log_text()[-1500:]
    if proc.signalled is not None:
        why = {"wall_timeout": "the run exceeded its wall-time budget",
               "sim_limit": f"its plan had not ended {SIM_MARGIN_S:g} s of simulated time after the "
                            f"scenario's planned end, counted from its first command (t = {sim_s:.1f} s)"
               }.get(ended_by, ended_by)
        raise OnboardRunError(f"timeout: {why}; rover-onboard was stopped by {proc.signalled} "
                              f"(exit {code}): {log_tail}")
    try:
        summary = load_summary(onboard_dir)
    except (OSError, ValueError) as exc:
        summary, unreadable = {}, f"left no readable summary: {exc}"
    else:
        unreadable = ""
    end = OnboardEnd(code, str(summary.get("stopped_by") or ""), str(summary.get("device_failure") or ""))
    if code != 0:
        cause = f"killed by signal {-code}" if code is not None and code < 0 else f"exited with {code}"
        problem = f"rover-onboard {cause}: {log_tail}"
    elif unreadable:
        problem = f"rover-onboard exited 0 but {unreadable}"
    elif not summary.get("plan_done"):
        where = summary.get("stopped_in") or {}
        problem = (f"rover-onboard did not complete its plan: stopped by {summary.get('stopped_by')} in "
                   f"phase {where.get('phase')} at device time {where.get('t_s')} s")
    else:
        problem = ""
    if problem and not judged:
        raise OnboardRunError(problem)
    return OnboardEnd(end.code, end.stopped_by, end.failure, problem)


def _truth_since(rig: HilRig, t0_s: float) -> list[tuple[float, dict]]:
    """sim_truth field values of the truth records from t0_s on, read under the rig's lock."""
    with rig.lock:
        return truth_since(rig.bench.world.truth, t0_s)


def truth_stamp(truth_t: np.ndarray, t: float) -> float:
    """The truth's line time nearest a device time (within 2 ms), else the device time."""
    j = int(np.argmin(np.abs(truth_t - t))) if len(truth_t) else -1
    return float(truth_t[j]) if j >= 0 and abs(truth_t[j] - t) < 0.002 else float(t)


def truth_stamper(truth_t: np.ndarray) -> Callable[[float], float]:
    """``truth_stamp`` against these times, by a binary search when they increase (a long run's lines are
    stamped again on each pass of the judging, and a scan of every time for each would cost N squared)."""
    truth_t = np.asarray(truth_t, dtype=float)
    if len(truth_t) < 2 or not np.all(np.diff(truth_t) > 0):
        return lambda t: truth_stamp(truth_t, t)
    last = len(truth_t) - 1

    def stamp(t: float) -> float:
        j = min(int(np.searchsorted(truth_t, t)), last)
        if j > 0 and abs(truth_t[j - 1] - t) <= abs(truth_t[j] - t):
            j -= 1  # of two as near, the earlier (np.argmin's)
        return float(truth_t[j]) if abs(truth_t[j] - t) < 0.002 else float(t)
    return stamp


def _judge(rig: HilRig, onboard_dir: Path, ended: OnboardEnd) -> tuple[dict, dict]:
    """Metrics from the onboard's output folder (times stamped with the truth's) and the truth, the fault
    metrics and the onboard's end; for a judged exit whose run is short, what is missing and why."""
    lrf_t = np.asarray(rig.bench.world.truth.channel("lrf", keys=["t"])["t"], dtype=float)
    metrics: dict = {}
    arrays: dict = {}
    unavailable: dict[str, str] = {}
    output: OnboardOutput | None = None
    try:
        output = read_output_sharded(onboard_dir, truth_stamper(lrf_t))
        judged = judge_onboard(rig.scn, output, rig.bench.world.truth)
        metrics, arrays = dict(judged.metrics), dict(judged.arrays)
    except (RoverError, OSError, ValueError, KeyError, IndexError) as exc:
        if not ended.problem:
            raise
        why = (f"{ended.problem.split(':', 1)[0]}; its output could not be judged "
               f"({type(exc).__name__}: {exc})")
        unavailable.update({c.metric: why[:300] for c in rig.scn.criteria})
    if output is not None and read_failed(output) is None:  # lines that could not be read: no fault metrics
        faulted = fault_metrics(output.summary, output.lines, output.records, rig.bench_faults())
        metrics.update(faulted.metrics)
        unavailable.update(faulted.unavailable)
    origin = rig.fault_plan.origin_s
    metrics["faults_origin_s"] = float("nan") if origin is None else origin
    metrics.update(ended.metrics())
    unavailable = {k: v for k, v in unavailable.items() if k not in metrics}
    if unavailable:
        metrics["metrics_unavailable"] = unavailable
    return metrics, arrays


RUNNER = Runner(run, link=True, attitude=True)
"""HIL mode as registered (scenarios.registry.RUNNERS): takes the run's recorder and the AMU interface."""
