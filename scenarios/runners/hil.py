"""HIL mode: the same world as direct mode behind the real wire protocols, the onboard program as its
own process; its output folder read back (estimator.onboard.results.read_output) and judged against the
truth by the judging step of both modes (scenarios.judging.onboard_run)."""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bench.hil.backends import BenchAmu, BenchLrf, BenchTilt, BenchWheels, MovingSchedule
from bench.hil.onboard_config import onboard_tables, to_toml
from bench.hil.onboard_process import ONBOARD_COMMAND, OnboardProcess
from bench.hil.pacing import PaceConfig, PacedLoop
from bench.rover.dims import WHEEL_NAMES
from estimator.errors import RoverError
from estimator.onboard.results import load_summary, read_output
from firmware_sim.devices import Backends, DeviceSet, DeviceSetConfig
from scenarios.format.schema import Scenario
from scenarios.judging.onboard_run import judge_onboard
from scenarios.registry import Runner
from scenarios.runners.direct import save_outputs
from scenarios.runners.link import KEY_FILE, RunLink, truth_since, write_key
from scenarios.runners.onboard_plan import estimator_table, plan_table, slip_tables
from scenarios.runners.setup_world import Bench, attitude_error, build_bench


class OnboardRunError(RoverError):
    """The onboard program did not complete its plan: stopped by a signal, timed out, or failed."""


SIM_MARGIN_S = 60.0
"""Simulated seconds past the scenario's planned end by which the onboard must have ended its plan."""
TRUTH_CHUNKS = "truth_chunks"
"""Folder of the run where the truth log spills while the world runs (joined into truth.npz at the end)."""
WALL_MARGIN_S = 120.0
"""Wall seconds of slack on top of the run's expected wall time before the runner gives up."""


class HilRig:
    """A scenario's bench with its devices on ports (the 'devices' command and the HIL runner).

    Live from power-on: the world runs from the first pass of the loop; the rover stands until its
    wheels are commanded, and the scenario's moving schedules (slip, push) start when they are.
    """

    def __init__(self, scn: Scenario, run_dir: Path, speed: float = 1.0, lrf_tcp_port: int = 0,
                 record_lines: bool = True, truth_records: int | None = None,
                 pty_dir: Path | None = None) -> None:
        self.scn = scn
        self.run_dir = Path(run_dir)
        self.bench: Bench = build_bench(scn)
        world = self.bench.world
        self._truth_dir = self.run_dir / TRUTH_CHUNKS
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
        backends = Backends(lrf=self.lrf, amu=self.amu,
                            tilt=self.tilt, wheels=self.wheels_backend)
        self.devices = DeviceSet(self.run_dir, backends, DeviceSetConfig(lrf_tcp_port=lrf_tcp_port), pty_dir)
        self.loop = PacedLoop(world, self.lrf, self.devices, self.lock, time.monotonic, time.sleep,
                              PaceConfig(speed=speed, record_lines=record_lines))
        self.endpoints: dict[str, str] = {}

    def _plan_started(self, t_s: float) -> None:
        """The onboard's first command: the sensors' random errors restart from their seeds, so a run's
        noise does not depend on how long the onboard took to start (the world ran meanwhile)."""
        self.amu.restart_errors(t_s)
        self.bench.lrf.reseed()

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
    onboard_dir = out_dir / "onboard"
    onboard_dir.mkdir(parents=True, exist_ok=True)
    t_wall0 = time.perf_counter()
    rig = HilRig(scn, out_dir, speed)
    try:
        rig.devices.tap = link.raw if link is not None else None
        rig.start()
        timing = _run_onboard(rig, onboard_dir, speed, link, attitude, onboard_command)
        if link is not None:
            link.progress("judging", rig.bench.world.clock.t_s, rig.bench.timeline.move_end_s)
        metrics, arrays = _judge(rig, onboard_dir)
        wall = time.perf_counter() - t_wall0
        sim_s = rig.bench.world.clock.t_s
        metrics.update(timing, sim_s=sim_s, wall_s=wall, speed=speed, attitude_interface=attitude,
                       real_time_factor=sim_s / wall if wall > 0 else float("nan"))
        outputs = save_outputs(out_dir, arrays, rig.bench)
        outputs["onboard"] = str(onboard_dir)
    finally:
        rig.close()
    return {"metrics": metrics, "outputs": outputs}


def telemetry_table(onboard_dir: Path, link: RunLink | None) -> dict:
    """The onboard's [telemetry] table: downlink to the run's recorder (and ground tools), a per-run key."""
    if link is None:
        return {"telemetry": {"enabled": False}}
    key = link.key_file or write_key(onboard_dir / KEY_FILE)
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
                 attitude: str = "can", onboard_command: Sequence[str] = ONBOARD_COMMAND) -> dict:
    """Start the onboard on the rig's ports; tick the world until it exits by itself (or time runs out)."""
    config_path = write_onboard_config(rig, onboard_dir, link, attitude)
    if link is not None:
        link.recorder.metadata("onboard_config", {"text": config_path.read_text(encoding="utf-8")})
        link.recorder.metadata("run", {"scenario": rig.scn.name, "mode": "hil", "seed": rig.scn.seed})
        link.watch(lambda: rig.bench.world.clock.t_s, lambda t0: _truth_since(rig, t0),
                   rig.bench.timeline.move_end_s)
    proc = OnboardProcess(config_path, onboard_dir / "onboard.log", onboard_command)
    budget_s = rig.bench.timeline.move_end_s + SIM_MARGIN_S
    proc.start()
    try:
        stats = rig.loop.run(lambda: not proc.running() or _past_plan(rig, budget_s),
                             timeout_wall_s=budget_s / min(speed, 1.0) + WALL_MARGIN_S)
        if stats.ended_by == "done" and proc.running():
            stats.ended_by = "sim_limit"
        code = proc.stop()
    finally:
        proc.close()
        if link is not None:
            link.stop_watch()
    emitted = np.array(sorted(stats.line_wall_s.items()), dtype=float).reshape(-1, 2)
    np.savez_compressed(onboard_dir / "emitted.npz", times=emitted)
    _check_onboard_ended(proc, code, stats.ended_by, rig.bench.world.clock.t_s, onboard_dir)
    return {"physics_steps": stats.steps, "max_lag_s": stats.max_lag_s, "loop_passes": stats.passes,
            "drive_start_s": rig.wheels_backend.drive_start_s}


def _past_plan(rig: HilRig, budget_s: float) -> bool:
    """True once the world has run ``budget_s`` of simulated time since the onboard's first command
    (its start-up, however long, does not count: the plan begins with that command)."""
    first = rig.tilt.first_command_s
    return first is not None and rig.bench.world.clock.t_s - first > budget_s


def _check_onboard_ended(proc: OnboardProcess, code: int | None, ended_by: str, sim_s: float,
                         onboard_dir: Path) -> None:
    """OnboardRunError unless the onboard exited 0 by itself with a summary of a complete plan."""
    log_tail = proc.log_text()[-1500:]
    if proc.signalled is not None:
        why = {"wall_timeout": "the run exceeded its wall-time budget",
               "sim_limit": f"its plan had not ended {SIM_MARGIN_S:g} s of simulated time after the "
                            f"scenario's planned end, counted from its first command (t = {sim_s:.1f} s)"
               }.get(ended_by, ended_by)
        raise OnboardRunError(f"timeout: {why}; rover-onboard was stopped by {proc.signalled} "
                              f"(exit {code}): {log_tail}")
    if code != 0:
        cause = f"killed by signal {-code}" if code is not None and code < 0 else f"exited with {code}"
        raise OnboardRunError(f"rover-onboard {cause}: {log_tail}")
    try:
        summary = load_summary(onboard_dir)
    except (OSError, ValueError) as exc:
        raise OnboardRunError(f"rover-onboard exited 0 but left no readable summary: {exc}") from exc
    if not summary.get("plan_done"):
        where = summary.get("stopped_in", {})
        raise OnboardRunError(f"rover-onboard did not complete its plan: stopped by "
                              f"{summary.get('stopped_by')} in phase {where.get('phase')} at device time "
                              f"{where.get('t_s')} s")


def _truth_since(rig: HilRig, t0_s: float) -> list[tuple[float, dict]]:
    """sim_truth field values of the truth records from t0_s on, read under the rig's lock."""
    with rig.lock:
        return truth_since(rig.bench.world.truth, t0_s)


def truth_stamp(truth_t: np.ndarray, t: float) -> float:
    """The truth's line time nearest a device time (within 2 ms), else the device time."""
    j = int(np.argmin(np.abs(truth_t - t))) if len(truth_t) else -1
    return float(truth_t[j]) if j >= 0 and abs(truth_t[j] - t) < 0.002 else float(t)


def _judge(rig: HilRig, onboard_dir: Path) -> tuple[dict, dict]:
    """Metrics from the onboard's output folder (times stamped with the truth's) and the truth."""
    lrf_t = np.asarray(rig.bench.world.truth.channel("lrf")["t"], dtype=float)
    output = read_output(onboard_dir, lambda t: truth_stamp(lrf_t, t))
    judged = judge_onboard(rig.scn, output, rig.bench.world.truth)
    return dict(judged.metrics), dict(judged.arrays)


RUNNER = Runner(run, link=True, attitude=True)
"""HIL mode as registered (scenarios.registry.RUNNERS): takes the run's recorder and the AMU interface."""
