"""HIL mode: the same world as direct mode behind the real wire protocols, the onboard program as its
own process, judged against the truth with the direct runner's judge (scenarios.judging.judge)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from bench.hil.backends import BenchAmu, BenchLrf, BenchTilt, BenchWheels
from bench.hil.loop import OnboardProcess, PaceConfig, PacedLoop, onboard_tables, to_toml
from bench.rover.dims import WHEEL_NAMES
from estimator.errors import DeviceError
from estimator.geometry.pairing import Attitude
from estimator.mapping.odometry import Pose
from estimator.mapping.pipeline import LineResult
from estimator.onboard.results import load_lines, load_summary
from estimator.onboard.slip_stage import load_records
from firmware_sim.devices import Backends, DeviceSet, DeviceSetConfig
from scenarios.format.schema import Scenario
from scenarios.judging.judge import judge, lines_in_phase
from scenarios.judging.slip_metrics import slip_metrics, travel_config
from scenarios.runners.direct import save_outputs
from scenarios.runners.link import KEY_FILE, TRUTH_PERIOD_S, RunLink, write_key
from scenarios.runners.onboard_plan import estimator_table, plan_table, slip_tables, timeline_of_phases
from scenarios.runners.setup_world import Bench, attitude_error, build_bench


class HilRig:
    """A scenario's bench with its devices on ports (the 'devices' command and the HIL runner)."""

    def __init__(self, scn: Scenario, run_dir: Path, speed: float = 1.0, lrf_tcp_port: int = 0) -> None:
        self.scn = scn
        self.run_dir = Path(run_dir)
        self.bench: Bench = build_bench(scn, run_tilt_plan=False)
        world = self.bench.world
        self.lock = threading.RLock()
        self.lrf = BenchLrf(world, self.lock)
        self.tilt = BenchTilt(world, self.bench.tilt, self.lock)
        backends = Backends(lrf=self.lrf, amu=BenchAmu(world, attitude_error(scn), self.lock),
                            tilt=self.tilt, wheels=BenchWheels(world, self.lock))
        self.devices = DeviceSet(self.run_dir, backends, DeviceSetConfig(lrf_tcp_port=lrf_tcp_port))
        self.loop = PacedLoop(world, self.lrf, self.devices, self.lock, time.monotonic, time.sleep,
                              PaceConfig(speed=speed))
        self.endpoints: dict[str, str] = {}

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
        """Stop the devices and release the world (idempotent)."""
        self.devices.stop()
        self.bench.close()


def run(scn: Scenario, out_dir: Path, *, speed: float = 1.0, link: RunLink | None = None) -> dict:
    """Run a scenario in HIL mode and judge it exactly like the direct runner (``link``: the recording)."""
    out_dir = Path(out_dir)
    onboard_dir = out_dir / "onboard"
    onboard_dir.mkdir(parents=True, exist_ok=True)
    t_wall0 = time.perf_counter()
    rig = HilRig(scn, out_dir, speed)
    try:
        rig.devices.tap = link.raw if link is not None else None
        rig.start()
        timing = _run_onboard(rig, onboard_dir, speed, link)
        metrics, arrays = _judge(rig, onboard_dir)
        wall = time.perf_counter() - t_wall0
        sim_s = rig.bench.world.clock.t_s
        metrics.update(timing, sim_s=sim_s, wall_s=wall, speed=speed,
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
    key = write_key(onboard_dir / KEY_FILE)
    return {"telemetry": {"send_to": link.onboard_send_to, "command_port": 0, "key_file": str(key)}}


def _run_onboard(rig: HilRig, onboard_dir: Path, speed: float, link: RunLink | None = None) -> dict:
    """Start the onboard on the rig's ports, pace the world until its plan ends, stop it."""
    extra = {**slip_tables(rig.scn), **telemetry_table(onboard_dir, link)}
    tables = onboard_tables(rig.endpoints, onboard_dir, wheels=rig.wheels(), plan=plan_table(rig.scn),
                            estimator=estimator_table(rig.scn), extra=extra)
    config_path = onboard_dir / "onboard.toml"
    config_path.write_text(to_toml(tables), encoding="utf-8")
    if link is not None:
        link.recorder.metadata("onboard_config", {"text": config_path.read_text(encoding="utf-8")})
        link.recorder.metadata("run", {"scenario": rig.scn.name, "mode": "hil", "seed": rig.scn.seed})
        link.watch(lambda: rig.bench.world.clock.t_s, lambda t0: _truth_since(rig, t0),
                   rig.bench.timeline.move_end_s)
    proc = OnboardProcess(config_path, onboard_dir / "onboard.log").start()
    try:
        rig.loop.hold(lambda: rig.tilt.commands > 0 or not proc.running(), timeout_wall_s=60.0)
        end_s = rig.bench.timeline.move_end_s + 5.0
        stats = rig.loop.run(lambda: not proc.running(), end_s, timeout_wall_s=end_s / speed + 120.0)
    finally:
        code = proc.stop()
        if link is not None:
            link.stop_watch()
    emitted = np.array(sorted(stats.line_wall_s.items()), dtype=float).reshape(-1, 2)
    np.savez_compressed(onboard_dir / "emitted.npz", times=emitted)
    if code != 0:
        raise DeviceError(f"rover-onboard exited with {code}: {proc.log_text()[-2000:]}")
    return {"physics_steps": stats.steps, "max_lag_s": stats.max_lag_s}


def _truth_since(rig: HilRig, t0_s: float) -> list[tuple[float, dict]]:
    """sim_truth field values of the truth records from t0_s on, one per TRUTH_PERIOD_S."""
    with rig.lock:
        ch = rig.bench.world.truth.channel("rover") if "rover" in rig.bench.world.truth.names else None
    if ch is None:
        return []
    out, next_t = [], t0_s
    for i in np.flatnonzero(ch["t"] >= t0_s):
        t = float(ch["t"][i])
        if t + 1e-9 < next_t:
            continue
        out.append((t, {"true_slip": float(ch["slip_1s"][i]), "true_travel_m": float(ch["travel_m"][i]),
                        **{f"{k}_m": float(ch[k][i]) for k in ("x", "y", "z")},
                        **{f"{k}_rad": float(ch[k][i]) for k in ("roll", "pitch", "yaw")}}))
        next_t = t + TRUTH_PERIOD_S
    return out


def truth_stamp(truth_t: np.ndarray, t: float) -> float:
    """The truth's line time nearest a device time (within 2 ms), else the device time."""
    j = int(np.argmin(np.abs(truth_t - t))) if len(truth_t) else -1
    return float(truth_t[j]) if j >= 0 and abs(truth_t[j] - t) < 0.002 else float(t)


def line_results(onboard_dir: Path, phase: str, truth_t: np.ndarray) -> list[LineResult]:
    """The onboard's saved lines of a phase as LineResults, stamped with the truth's line times."""
    cols = load_lines(onboard_dir, phase)
    out = []
    for i, t in enumerate(cols["t_s"]):
        t_s = truth_stamp(truth_t, float(t))
        sel = cols["row"] == i
        steps = cols["steps"][sel]
        out.append(LineResult(
            i, t_s, float(cols["tilt_rad"][i]),
            Attitude(float(cols["roll_rad"][i]), float(cols["pitch_rad"][i]), float(cols["yaw_rad"][i])),
            Pose(t_s, tuple(cols["position_m"][i]), float(cols["yaw_rad"][i]), float(cols["travel_m"][i])),
            cols["points_compensated"][sel], cols["points_uncompensated"][sel], steps,
            np.ones(len(steps), bool), bool(cols["attitude_changed"][i]), bool(cols["pose_held"][i])))
    return out


def _judge(rig: HilRig, onboard_dir: Path) -> tuple[dict, dict]:
    """Metrics from the onboard's output folder and the truth, with the shared judge."""
    bench = rig.bench
    summary = load_summary(onboard_dir)
    tl = timeline_of_phases(summary["phases"])
    lrf_t = np.asarray(bench.world.truth.channel("lrf")["t"], dtype=float)
    results = line_results(onboard_dir, "reference", lrf_t) + line_results(onboard_dir, "moving", lrf_t)
    judged = judge(results, bench.world.truth, tl, lines_emitted_moving=lines_in_phase(lrf_t, tl),
                   average_standing=bool(rig.scn.estimator.get("average_standing", True)))
    metrics = dict(judged.metrics)
    metrics.update(onboard_lines_lost=summary["lines_lost"], onboard_device_errors=summary["device_errors"],
                   onboard_stopped_by=summary["stopped_by"])
    arrays = dict(judged.arrays)
    if rig.scn.estimator.get("slip", False):
        records = load_records(onboard_dir, lambda t: truth_stamp(lrf_t, t))
        extra, slip_arrays = slip_metrics(records, bench.world.truth.channel("rover"), tl,
                                          travel_config(rig.scn.estimator))
        metrics.update(extra)
        arrays.update(slip_arrays)
    return metrics, arrays
