"""The onboard program's main loop, over devices opened by the caller (cli.py for ``rover-onboard``).

Reads the LRF (SCIP driver) and the CAN devices (AMU, tilt motor, wheels), runs the sweep
controller, feeds every decoded sample to the pipeline (pairing at each line's own device time),
keeps the lines of the reference and moving sweeps, and writes its results to the output folder at
the end of the plan or when stopped (the stop event: SIGTERM/SIGINT). Data time is device time only;
the bench is never imported.

Exit codes and error messages: estimator/onboard/exits.py. Device checks at open: devices.py.
The app's parts know each other through estimator/onboard/ports.py: the devices it drives (LrfDevice,
CanDevice), its Counters, and the GroundPort its ground link (ground/session.py) calls: what the ground's
commands change is held by ground/commands.py (WheelHold, ScanSwitch).
"""

from __future__ import annotations

import logging
import math
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from estimator.errors import DeviceError, DeviceTimeout, DiskFullError, RoverError
from estimator.geometry.pairing import line_window
from estimator.mapping.odometry import OdometryConfig
from estimator.mapping.pipeline import LineResult, Pipeline, PipelineConfig
from estimator.onboard.accounting import LineAccount, line_accounting
from estimator.onboard.adapter_status import AdapterStatus
from estimator.onboard.clocks import DeviceClocks
from estimator.onboard.config import OnboardConfig
from estimator.onboard.controller import SWEEPS, Command, Drive, SweepController, TiltMove
from estimator.onboard.data_checks import (
    ATTITUDE_FLAGGED,
    ATTITUDE_WAIT_S,
    AmuKeeper,
    AttitudeChecks,
    FlaggedTimes,
    LineChecks,
)
from estimator.onboard.devices import device_stats
from estimator.onboard.exits import PLAN_DONE_MARK
from estimator.onboard.fault_log import FaultLog, FaultTally, port_losses
from estimator.onboard.ground.commands import ScanSwitch, WheelHold
from estimator.onboard.ports import CanDevice, Counters, DeviceWatch, LrfDevice, OnboardStatus
from estimator.onboard.results import ResultCollector, reserve_summary, write_summary
from estimator.onboard.slip_stage import OnboardSlip, travel_config
from estimator.onboard.stall import StallWatch
from estimator.onboard.tilt_schedule import TiltSchedule
from estimator.protocols.samples import AttitudeSample, ScanLine, TiltSample
from estimator.protocols.telemetry import PHASES
from estimator.slip.refine import StreamRefiner, refine_config

if TYPE_CHECKING:
    from estimator.onboard.ground.session import GroundLink
    from estimator.slip.travel import TravelRecord

log = logging.getLogger("rover-onboard")
T = TypeVar("T")
PHASE_CODES = {name: code for code, name in PHASES.items()}
"""The plan's phases by name, as the status packet carries them."""


def pipeline_config(cfg: OnboardConfig) -> PipelineConfig:
    """The pipeline's configuration from the onboard config."""
    est = cfg.estimator
    odo = OdometryConfig(counts_per_rev=cfg.can.counts_per_rev, wheel_radius_m=est.wheel_radius_m,
                         mode=est.odometry)
    return PipelineConfig(odometry=odo, average_attitude=est.average_attitude, use_wheels=est.use_wheels,
                          attitude_change_threshold_deg=est.attitude_change_threshold_deg,
                          keep_points=False)  # the results keep them (estimator/onboard/results.py)


DRAIN_POLLS = 400
"""Passes of the main loop the program waits, after its plan, for the last lines of the sweep."""
STREAM_END_S = 0.3
"""Wall seconds the program reads on after its stream's QT, for the scans sent before it."""
AFTER_STOP = "after_stop"
"""Reject reason of the lines that arrived after the stream's stop (sent before it)."""
COLLECT_BUDGET_S = 0.05
"""Wall seconds one pass gives the line results (the slip stage's matching) before it reads the devices
again: an onboard behind its stream (a loaded host) still watches its devices every pass (a stall, the
adapter's flags, a silence), while its lines wait in order; a pass takes one result at least."""
DATA_GAP = "data_gap"
"""Reject reason (and fault kind, device ``can``) of the lines whose attitude, tilt or wheel samples have a
gap over the line (the pipeline's ``max_data_gap_s``: a CAN adapter away, frames lost): never used, and the
slip stage restarts its filter after them."""


class OnboardApp:
    """The main loop over opened devices (the drivers, or fakes with the same methods in tests).

    It is the ``GroundPort`` (estimator/onboard/ports.py) of its ground link: hold_wheels, set_scanning,
    new_reference and status.
    """

    def __init__(self, cfg: OnboardConfig, lrf: LrfDevice, can: CanDevice,
                 stop: threading.Event | None = None) -> None:
        self.cfg = cfg
        self.lrf = lrf
        self.can = can
        self.stop_event = stop or threading.Event()
        self.controller = SweepController(cfg.plan)
        self.pipeline = Pipeline(pipeline_config(cfg))
        self.collector = ResultCollector(self.pipeline.config.region)
        self.gaps = LineAccount()
        """Every LRF line in its slot: lost, duplicated, late (estimator/onboard/accounting.py)."""
        self.wheels = WheelHold(can)
        self.scan = ScanSwitch(lrf, cfg.lrf, self.gaps)
        est = cfg.estimator
        refine = refine_config(est.attitude_sigma_deg, est.average_standing) if est.refine_attitude else None
        self.slip = OnboardSlip(travel_config(cfg), refine=refine) if cfg.slip.enabled else None
        """The travel/slip stage and its alarms; it refines the moving lines too (on its reference map)."""
        self.refiner = StreamRefiner(refine) if refine is not None and self.slip is None else None
        """The attitude refinement of a run without the slip stage."""
        self.tilt_schedule = TiltSchedule(cfg.tilt_schedule, (cfg.plan.start_deg, cfg.plan.end_deg)) \
            if cfg.tilt_schedule.enabled else None
        """The moving nod narrowed while the stuck risk is high ([tilt_schedule]; off: the plan's nod)."""
        self.resweeps: list[dict[str, float]] = []
        """The reference sweeps the onboard took by itself ([slip] resweep_after_m): line time, travel."""
        self._resweep_due: dict[str, float] | None = None
        self.waiting: deque[ScanLine] = deque()
        self.counters = Counters()
        self.stopped_by = "plan"
        self.disk_full: DiskFullError | None = None
        """The output's disk found full (the run stopped; its summary says so, the exit is 3)."""
        self.stopped_in: dict[str, Any] | None = None
        """Where a stop by signal or device fault caught the plan: phase and device time."""
        self.device_failure: str | None = None
        self.watches: Sequence[DeviceWatch] = ()
        """Device silence watches (estimator/onboard/watchdog.py), fed by every poll."""
        self.ground: GroundLink | None = None
        self.monotonic: Callable[[], float] = time.monotonic
        """The onboard's wall clock (monotonic): when it saw a fault, never data time."""
        self.started_s = self.monotonic()
        self.clocks = DeviceClocks(self.onboard_s)
        """The devices' clocks (estimator/onboard/clocks.py): a clock that restarts is a reboot."""
        self.fault_log = FaultLog(self.onboard_s)
        """Port losses seen in the drivers' counters (estimator/onboard/fault_log.py)."""
        self.fault_log.watch("lrf", lambda: port_losses(lrf))
        self.fault_log.watch("can", lambda: port_losses(getattr(can, "bus", None)))
        self.fault_log.watch("attitude", lambda: port_losses(getattr(can, "amu", None)))
        self.rejected: dict[str, int] = {}
        """Lines received but not used, by reason (``device_rebooted``, ``duplicate``, ``no_echo``, ...)."""
        self.samples_rejected: dict[str, int] = {}
        self.tally = FaultTally(self.onboard_s)
        """Data faults by kind, with their first and last onboard time (the summary's faults)."""
        self.line_checks = LineChecks()
        self.attitude_checks = AttitudeChecks(lambda kind: self.tally.seen(kind, "amu"))
        self.flagged = FlaggedTimes()
        """The attitude samples flagged: a line over one is rejected (estimator/onboard/data_checks.py)."""
        self.amu_keeper = AmuKeeper(lambda: self._guarded_call(can.start_amu), self.onboard_s,
                                    lambda kind: self.tally.seen(kind, "amu"))
        self.stalls = StallWatch(cfg.plan.tolerance_deg, cfg.can.counts_per_rev, cfg.estimator.wheel_radius_m,
                                 self.tally.seen)
        """A tilt or wheel standing while commanded: fault ``stalled`` (estimator/onboard/stall.py)."""
        self.adapter = AdapterStatus(lambda: getattr(getattr(can, "bus", None), "port", None), self.onboard_s,
                                     self.tally.seen)
        """The SLCAN adapter's status flags, asked for during the run (onboard/adapter_status.py)."""
        self.results_outside_sweeps = 0
        """Pipeline results whose phase turned out not to be a sweep."""
        self._finished = False
        self._opened = 0
        self._data_gaps = 0
        self._results: deque[LineResult] = deque()
        """Line results not yet through the slip stage (``_collect``'s budget)."""
        self.seen_s: dict[str, float] = {}
        """Onboard monotonic time each device (lrf, amu, motors) last delivered data: the status packet."""
        self.pass_started_s = self.monotonic()

    def onboard_s(self) -> float:
        """Onboard time: wall seconds since the app started (the time faults are reported in)."""
        return self.monotonic() - self.started_s

    def _send(self, commands: Sequence[Command]) -> None:
        for cmd in commands:
            if isinstance(cmd, TiltMove):
                self.stalls.commanded_tilt(cmd.target_deg, cmd.rate_deg_s)
                self.can.command_tilt(cmd.target_deg, cmd.rate_deg_s)
            elif isinstance(cmd, Drive):
                self.wheels.drive(cmd.speed_m_s)

    def step(self) -> None:
        """One pass: read both drivers, advance the controller, feed the pipeline."""
        self.pass_started_s = self.monotonic()
        lines = self._guarded(self.lrf.poll)
        wait_s = 0.0 if lines else self.cfg.poll_s  # lines to process: do not wait for CAN frames
        samples = self._guarded(lambda: self.can.poll(timeout_s=wait_s))
        self._seen(lines, samples)
        self.adapter.poll()
        for watch in self.watches:
            watch.fed(samples)
        self.fault_log.update(self._delivered(lines, samples))
        attitude = sum(isinstance(s, AttitudeSample) for s in samples)
        self.amu_keeper.fed(attitude, len(samples) - attitude)
        self._wire_rejects()
        lines, samples = self._cut_at_reboot(lines, samples)
        if (newest_s := self.stalls.polled(samples)) is not None:
            self.controller.polled(newest_s)
        for sample in samples:
            self.counters.samples += 1
            if isinstance(sample, AttitudeSample) and not self._attitude_ok(sample):
                continue
            self.stalls.commanded_wheels(self.wheels.sent_m_s)
            self.stalls.sample(sample)
            self.pipeline.add(self.stalls.usable(sample))
            if isinstance(sample, TiltSample):
                self._send(self.controller.on_tilt(sample))
        if self.stalls.wheels.resend_due(self.cfg.plan.command_retry_s):
            self._guarded_call(self.wheels.resend)
        for line in lines:
            self.counters.lines_received += 1
            self._arrived(line)
        self._route_lines()
        self._collect()
        self._resweep_if_due()
        if self.ground is not None:
            self.ground.poll(self.controller.t_known_s)
        if self.clocks.reboot is not None:
            raise DeviceError(self.clocks.reboot.message())

    def _seen(self, lines: Sequence[ScanLine], samples: Sequence[object]) -> None:
        """Note which devices delivered data in this pass (the status packet's ages)."""
        now = self.monotonic()
        attitude = sum(isinstance(s, AttitudeSample) for s in samples)
        for name, n in (("lrf", len(lines)), ("amu", attitude), ("motors", len(samples) - attitude)):
            if n:
                self.seen_s[name] = now

    def heartbeat(self) -> tuple[float, dict[str, Any]]:
        """(device time, status fields but the boot id) for the heartbeat thread: plain attributes only."""
        now = self.monotonic()
        ages = {f"{name}_age_s": now - self.seen_s[name] if name in self.seen_s else math.nan
                for name in ("lrf", "amu", "motors")}
        return self.controller.t_known_s, {
            "uptime_s": now - self.started_s, "phase": PHASE_CODES.get(self.controller.phase, 0),
            "wheels_stopped": int(self.wheels.held), "scanning": int(self.scan.on), **ages,
            "busy_s": max(0.0, now - self.pass_started_s)}

    def _reject(self, reason: str, n: int = 1, device: str = "lrf") -> None:
        """``n`` received lines not used, for ``reason`` (a data fault of the summary)."""
        self.rejected[reason] = self.rejected.get(reason, 0) + n
        self.tally.seen(reason, device, n)

    def _wire_rejects(self) -> None:
        """The LRF driver's unusable replies since the last pass, into the account and the fault tally."""
        stats = getattr(self.lrf, "stats", None)
        wire = getattr(stats, "wire_rejects", None)
        if not callable(wire):
            return
        before = dict(self.gaps.wire_rejected)
        self.gaps.wire(wire())
        for reason, n in self.gaps.wire_rejected.items():
            self.tally.seen(f"lrf_{reason}", "lrf", n - before.get(reason, 0))

    def _reopenings(self) -> int:
        """How often the LRF driver reopened its port so far (reconnects after a loss or a silence)."""
        stats = device_stats(self.lrf)
        return sum(int(stats.get(k, 0)) for k in ("reconnects", "timeouts", "port_losses"))

    def _arrived(self, line: ScanLine) -> None:
        """One received line: into its slot, judged, and waiting for its phase unless rejected."""
        lost = self.gaps.lost
        opened, self._opened = self._opened, self._reopenings()
        reason = self.gaps.add(line.t_s, reopened=self._opened != opened)
        if self.gaps.lost > lost:
            self.tally.seen("lines_lost", "lrf", self.gaps.lost - lost)
        if reason is not None:
            self._reject(reason)
        elif self.scan.on:
            self.waiting.append(line)
        else:
            self.counters.lines_scanning_off += 1

    def _attitude_ok(self, sample: AttitudeSample) -> bool:
        """False for an attitude sample flagged by its checks (counted, its time kept, never fed)."""
        reason = self.attitude_checks.judge(sample)
        self.flagged.judged(sample.t_s, reason is not None)
        if reason is None:
            return True
        self.samples_rejected[reason] = self.samples_rejected.get(reason, 0) + 1
        return False

    def _guarded_call(self, action: Callable[[], None]) -> None:
        """A device command; a device error is counted and the loop goes on."""
        def run() -> list[None]:
            action()
            return []

        self._guarded(run)

    @staticmethod
    def _delivered(lines: Sequence[ScanLine], samples: Sequence[object]) -> list[str]:
        """The devices that delivered data in one poll (the fault log's sign that a lost port is back)."""
        return ([*(["lrf"] if lines else []), *(["can"] if samples else []),
                 *(["attitude"] if any(isinstance(s, AttitudeSample) for s in samples) else [])])

    def _cut_at_reboot(self, lines: list[ScanLine], samples: list[T]) -> tuple[list[ScanLine], list[T]]:
        """A poll's lines and samples up to a device's clock restart; the rest is rejected and counted."""
        lines, cut_lines = self.clocks.cut_lines(lines)
        samples, cut_samples = self.clocks.cut_samples(samples)
        fault = self.clocks.reboot
        if cut_lines and fault is not None:
            self.counters.lines_received += cut_lines
            self.rejected[fault.reason] = self.rejected.get(fault.reason, 0) + cut_lines
        if cut_samples and fault is not None:
            self.samples_rejected[fault.reason] = self.samples_rejected.get(fault.reason, 0) + cut_samples
        return lines, samples

    def _guarded(self, read: Callable[[], Iterable[T]]) -> list[T]:
        """A driver read; a device error is counted and the loop goes on (the driver reconnects)."""
        try:
            return list(read())
        except RoverError as exc:
            self.counters.device_errors += 1
            log.warning("device error (counted, continuing): %s", exc)
            return []

    def _route_lines(self, final: bool = False) -> None:
        """Give each waiting line, once its phase is known, to the pipeline if it is in a sweep.

        A line in a sweep waits, too, until the attitude samples over it have been judged (or the bus time
        is ``ATTITUDE_WAIT_S`` past it, or the run ends: ``final``); a line over a flagged sample is
        rejected ``attitude_flagged``. The checks of the line itself (a repeat, a no-echo burst:
        estimator/onboard/data_checks.py) are made here, with the tilt over it known.
        """
        while self.waiting and self.controller.decided(self.waiting[0].t_s):
            line = self.waiting[0]
            if self.controller.phase_of_line(line.t_s) not in SWEEPS:
                self.waiting.popleft()
                self.counters.lines_outside_sweeps += 1
                continue
            t0, t1 = line_window(line)
            judged = self.flagged.checked_until_s >= t1 + 0.02
            if not (judged or final or self.controller.done
                    or self.controller.t_known_s >= t1 + ATTITUDE_WAIT_S):
                return
            self.waiting.popleft()
            reason = self.line_checks.judge(line, self.pipeline.pairing.tilt_at(0.5 * (t0 + t1)))
            if reason is None and self.flagged.overlaps(t0, t1):
                reason = ATTITUDE_FLAGGED
            if reason is not None:
                self._reject(reason)
                continue
            self.pipeline.add(line)
            self.counters.lines_fed += 1

    def _collect(self, final: bool = False) -> None:
        """The pipeline's line results through the slip stage into the results, for ``COLLECT_BUDGET_S`` of
        wall time a pass at most (all of them when ``final``); the rest wait for the next passes."""
        gaps = self.pipeline.stats.get("dropped_data_gap", 0)
        if gaps > self._data_gaps:
            self.tally.seen(DATA_GAP, "can", gaps - self._data_gaps)
            self._data_gaps = gaps
        self._results.extend(self.pipeline.drain_results())
        deadline = self.monotonic() + COLLECT_BUDGET_S
        while self._results:
            if not self._collect_one(final):
                return
            if not final and self.monotonic() >= deadline:
                return

    def _collect_one(self, final: bool) -> bool:
        """The oldest result waiting through the slip stage; False while its reference map is being built
        (estimator/onboard/slip_stage.py: it waits, the loop goes on)."""
        phase = self.controller.phase_of_line(self._results[0].t_s)
        if phase == "moving" and self.slip is not None and not self.slip.ready(wait=final):
            return False
        result = self._results.popleft()
        self.results_outside_sweeps += int(phase not in SWEEPS)
        if phase in SWEEPS:
            if self.refiner is not None:
                result = self.refiner.add(phase, result)
            slip = self.slip
            self._keep([(phase, result)] if slip is None else self._slip_line(slip, phase, result))
        return True

    def _keep(self, ready: Iterable[tuple[str, LineResult]]) -> None:
        """(phase, line) pairs into the results and down to the ground."""
        for phase, result in ready:
            self.collector.add(phase, result)
            if self.ground is not None:
                self.ground.line(phase, result)

    def _slip_line(self, slip: OnboardSlip, phase: str, result: LineResult) -> list[tuple[str, LineResult]]:
        """The travel stage and alarms on one line (alarms logged); the lines placed for the map so far."""
        rec, ready = slip.step(phase, result)
        if rec is not None and self.ground is not None:
            self.ground.record(rec, self.cfg.alarm.persist_s)
        if rec is not None and self.tilt_schedule is not None:
            nod = self.tilt_schedule.update(rec.t_s, rec.alarms, self.controller.t_known_s)
            if nod is not None:
                log.info("tilt schedule: the nod %s to %.1f..%.1f deg at t=%.3f s",
                         "narrows" if self.tilt_schedule.narrow else "widens", *nod, rec.t_s)
                self._send(self.controller.set_nod(*nod))
        if rec is not None and phase == "moving":
            self._travel_seen(rec)
        for alarm in () if rec is None else rec.alarms:
            log.warning("stuck-risk %s at t=%.3f s: slip %.3f (threshold %.2f, sigma %.3f)",
                        alarm.level.name.lower(), alarm.t_s, alarm.value, alarm.threshold, alarm.sigma)
        return ready

    def _travel_seen(self, rec: TravelRecord) -> None:
        """A new reference sweep falls due once a valid line's travel since the last one reaches
        ``[slip] resweep_after_m`` (taken after the pass, by ``_resweep_if_due``)."""
        limit_m = self.cfg.slip.resweep_after_m
        if limit_m > 0.0 and self._resweep_due is None and rec.travel.valid and rec.travel.y_m >= limit_m:
            self._resweep_due = {"t_s": rec.t_s, "travel_m": rec.travel.y_m}

    def _resweep_if_due(self) -> None:
        """The due reference sweep, through ``new_reference`` as the ground command takes it."""
        due, self._resweep_due = self._resweep_due, None
        if due is None or self.controller.phase != "moving":
            return
        if (refused := self.new_reference()) == "":
            self.resweeps.append({**due, "commanded_s": self.controller.t_known_s})
            log.info("new reference sweep after %.3f m of travel (line t=%.3f s)", due["travel_m"],
                     due["t_s"])
        else:
            log.warning("resweep after %.3f m not taken: %s", due["travel_m"], refused)

    @property
    def answers_slip(self) -> bool:
        """True when the plan's commands answer the slip stage ([tilt_schedule], [slip] resweep_after_m): a
        runner that steps the world itself then waits for the stage (``catch_up``)."""
        return self.tilt_schedule is not None or (self.slip is not None and self.cfg.slip.resweep_after_m > 0)

    def run(self) -> dict[str, Any]:
        """Run the plan to its end (or until stopped); always stops the rover and writes the results.

        A signal (the stop event) stops reading at once: the results so far are written with
        ``stopped_by = "signal"`` and where it happened. A device that falls silent (a watch) ends the
        run the same way with ``stopped_by = "device"``.
        """
        out = Path(self.cfg.output_dir)
        reserve_summary(out)  # the summary's room, taken before the run can fill the disk
        self.open_ground()
        self.collector.spill_to(out)  # memory flat however long it drives
        try:
            self.begin()
            self._loop_plan()
            if self.stopped_by == "plan":
                print(f"{PLAN_DONE_MARK} (device time {self.controller.t_known_s:.3f} s); "
                      "reading the last lines", file=sys.stderr, flush=True)
                self._drain_last_lines()
        except DeviceError as exc:
            reboot = self.clocks.reboot
            if reboot is None and isinstance(exc, DeviceTimeout):
                self.tally.seen("silent", str(exc).split(":", 1)[0])
            self._stop("device", reboot.message() if reboot is not None else self.fault_log.cause(str(exc)))
        except DiskFullError as exc:  # a shard found no room: the summary still says what was done
            self.disk_full = exc
            self._stop("disk_full", str(exc))
        finally:
            self._shutdown()
        try:
            return self.finish()
        finally:
            self.close_ground()

    def open_ground(self) -> None:
        """Open the telemetry link when the config enables it (``run`` does; an in-process runner may)."""
        if self.cfg.telemetry.enabled and self.ground is None:
            from estimator.onboard.ground.session import GroundLink

            self.ground = GroundLink(self.cfg, self)

    def close_ground(self) -> None:
        """Close the telemetry link's sockets (its counters stay for the summary)."""
        if self.ground is not None:
            self.ground.close()

    def _loop_plan(self) -> None:
        """Steps until the plan is done, a signal arrives or a device watch fires."""
        while not self.controller.done:
            if self.stop_event.is_set():
                self._stop("signal")
                return
            self.step()
            for watch in self.watches:
                watch.check()

    def _stop(self, by: str, failure: str | None = None) -> None:
        """Note why and where the plan stopped before its end."""
        if self.stopped_by != "plan":
            return
        self.stopped_by, self.device_failure = by, failure
        self.stopped_in = {"phase": self.controller.phase, "t_s": self.controller.t_known_s,
                           "lines_received": self.counters.lines_received}
        log.warning("stopped by %s in phase %s at device time %.3f s%s", by, self.controller.phase,
                    self.controller.t_known_s, f": {failure}" if failure else "")

    def begin(self) -> None:
        """Start the LRF stream and the AMU, and send the plan's first commands."""
        self.scan.start()
        self.can.start_amu()
        self._send(self.controller.start())

    def hold_wheels(self, hold: bool) -> str:
        """stop_wheels / resume: the wheels held at 0 (True) or back at the plan's speed (False)."""
        return self.wheels.hold(hold)

    def set_scanning(self, on: bool) -> str:
        """set_scanning: the LRF stream off, its lines ignored (False), or on again (True)."""
        return self.scan.set(on)

    def new_reference(self) -> str:
        """new_reference: a new standing reference sweep now, and a new reference map from it."""
        self._collect(final=True)  # the results waiting belong to the sweeps before it
        commands = self.controller.new_reference()
        if not commands:
            return f"no new reference in phase {self.controller.phase}"
        if self.slip is not None:
            self.slip.new_reference()
        if self.refiner is not None:
            self.refiner.new_reference()
        if self.tilt_schedule is not None:
            self.tilt_schedule.reset(self.controller.t_known_s)
        self._send(commands)
        return ""

    def status(self) -> OnboardStatus:
        """The counters and states the telemetry's counter packets report."""
        faults = self.faults()
        return OnboardStatus(self.counters, dict(self.pipeline.stats), self.gaps.lost, self.gaps.out_of_order,
                             device_stats(self.lrf), device_stats(self.can), self.wheels.held, self.scan.on,
                             sum(int(str(f["count"])) for f in faults), self.latest_fault(),
                             self.line_accounting())

    def last_lines_in(self) -> bool:
        """True once a line starting after the plan's last phase has arrived (the sweep is complete)."""
        end_s = max((t1 for t0, t1 in self.controller.intervals.values()), default=-math.inf)
        latest = self.gaps.last_t_s
        return latest is not None and latest >= end_s

    def _drain_last_lines(self) -> None:
        """After the plan, read on until the LRF has delivered every line of the last sweep.

        The lines of the sweep's last rotations are still on their way when the tilt reports the
        end; they are complete once a line starting after the sweep's end (device time) arrives.
        ``DRAIN_POLLS`` bounds the wait when the LRF has gone quiet; a signal meanwhile is a stop.
        """
        for _ in range(DRAIN_POLLS):
            if self.last_lines_in():
                return
            if self.stop_event.is_set():
                self._stop("signal")
                if self.stopped_in is not None:
                    self.stopped_in["phase"] = "drain"
                return
            self.step()

    def _shutdown(self) -> None:
        """Stop the wheels and the streams; a failing device does not prevent writing the results."""
        actions: tuple[Callable[[], None], ...] = (lambda: self._send(self.controller.stop()), self.lrf.stop,
                                                   self.can.stop_amu)
        for action in actions:
            try:
                action()
            except Exception as exc:  # keep shutting down
                log.warning("shutdown: %s", exc)
        self._read_stream_end()

    def _read_stream_end(self) -> None:
        """After the QT: the scans sent before it, read until the QT reply (``STREAM_END_S`` at most).

        They are scans the sensor emitted: each is placed in its slot (a gap before it is lost) and
        rejected ``after_stop``, so that the accounting covers the stream up to its end.
        """
        deadline = time.monotonic() + STREAM_END_S
        while not getattr(self.lrf, "stream_closed", True) and time.monotonic() < deadline:
            lines = self._guarded(self.lrf.poll)
            self._wire_rejects()
            lines, _ = self._cut_at_reboot(lines, [])
            for line in lines:
                self.counters.lines_received += 1
                lost = self.gaps.lost
                reason = self.gaps.add(line.t_s) or AFTER_STOP
                self.tally.seen("lines_lost", "lrf", self.gaps.lost - lost)
                self.rejected[reason] = self.rejected.get(reason, 0) + 1
            if not lines:
                time.sleep(0.005)

    def catch_up(self) -> None:
        """Every line result waiting goes through the slip stage now (its reference map's build waited for).

        A runner that steps the world itself (direct mode) calls it after each pass when the tilt answers
        the slip stage (``[tilt_schedule]``): the tilt's commands then come at the same device time on any
        host, as soon as the pipeline gives each line (on the rover they come after the stage's lag)."""
        self._collect(final=True)
        self._resweep_if_due()

    def flush(self) -> None:
        """Route the lines still waiting, flush the pipeline and collect its last results."""
        self._route_lines(final=True)
        self.pipeline.flush()
        self._collect(final=True)
        if self.slip is not None:
            self._keep(self.slip.flush())

    def finish(self) -> dict[str, Any]:
        """Flush, then write the results and the summary to the output folder."""
        self.flush()
        self._finished = True
        out = Path(self.cfg.output_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths: dict[str, str] = {}
        try:
            if self.disk_full is None:
                paths = self.collector.write(out)
                if self.slip is not None:
                    paths["travel_moving"] = str(self.slip.write(out))
        except DiskFullError as exc:
            self.disk_full = exc
            self._stop("disk_full", str(exc))
        summary = self.summary()
        summary["files"] = paths
        if self.disk_full is not None:
            summary["disk_full"] = str(self.disk_full)
        write_summary(out, summary)
        if self.disk_full is not None:
            raise self.disk_full  # exit 3, the file and the space left named, the summary written
        return summary

    def faults(self) -> list[dict[str, object]]:
        """The faults seen (port losses, a reboot or clock jump, data faults by kind), by first onboard time.

        Each: ``kind``, ``device``, ``t_onboard_s`` (first seen), ``last_onboard_s``, ``count``, and the
        kind's own fields (a port loss: ``data_back_at_onboard_s``; a reboot: the device times around it).
        """
        seen = [(loss.t_onboard_s, loss.as_dict()) for loss in self.fault_log.losses]
        if (reboot := self.clocks.reboot) is not None:
            seen.append((reboot.t_onboard_s, reboot.as_dict()))
        seen += [(entry.t_onboard_s, entry.as_dict()) for entry in self.tally.entries()]
        return [fault for _, fault in sorted(seen, key=lambda pair: pair[0])]

    def latest_fault(self) -> str:
        """The kind of the fault seen last ('' before any)."""
        faults = self.faults()
        return str(max(faults, key=lambda f: float(str(f["last_onboard_s"])))["kind"]) if faults else ""

    def rejected_lines(self) -> dict[str, int]:
        """Every reason a received line was not used, with its count so far (the wire's apart)."""
        stats, c = self.pipeline.stats, self.counters
        reasons = {**self.rejected, "outside_sweeps": c.lines_outside_sweeps + self.results_outside_sweeps,
                   "scanning_off": c.lines_scanning_off,
                   "before_first_attitude": stats.get("dropped_early", 0),
                   "no_attitude_or_tilt": stats.get("dropped_at_flush", 0),
                   DATA_GAP: stats.get("dropped_data_gap", 0),
                   "pipeline_overflow": stats.get("dropped_overflow", 0) + stats.get("results_overflow", 0)}
        return {k: v for k, v in reasons.items() if v}

    def line_accounting(self) -> dict[str, Any]:
        """The summary's ``line_accounting``: emitted = used + rejected + lost (onboard/accounting.py).

        After the run (``finish``): the lines still waiting for a phase that was never decided are
        rejected ``run_ended``; a difference left would be a line lost inside the onboard, reported as
        ``unaccounted`` (never expected).
        """
        used = sum(self.collector.counts().values())
        rejected = self.rejected_lines()
        if self.waiting:
            rejected["run_ended"] = len(self.waiting)
        in_flight = self.counters.lines_received - used - sum(rejected.values())
        if in_flight and self._finished:
            log.warning("line accounting: %d received lines in no bucket", in_flight)
            rejected["unaccounted"] = in_flight
        out = line_accounting(self.gaps, self.counters.lines_received, used, rejected)
        if not self._finished:
            out["in_flight"] = in_flight
        return out

    def refinement_summary(self) -> dict[str, int | str] | None:
        """The attitude refinement's counts (None when the moving lines keep the sensor's attitude)."""
        if self.slip is not None:
            return self.slip.refinement_summary()
        return None if self.refiner is None else self.refiner.summary()

    def summary(self) -> dict[str, Any]:
        """Counters of the run: lines, phases, pipeline drops, driver statistics; the faults with their
        onboard time, counted from ``started_monotonic_s`` (the host's monotonic clock at the app's start)."""
        intervals = {k: list(v) for k, v in self.controller.intervals.items()}
        return {
            "stopped_by": self.stopped_by, "plan_done": self.stopped_by == "plan" and self.controller.done,
            "stopped_in": self.stopped_in, "device_failure": self.device_failure,
            "tilt_retries": self.controller.tilt_retries, "wheel_retries": self.wheels.resent,
            "adapter_status": self.adapter.summary(),
            "phases": intervals, "lines_processed": self.collector.counts(),
            "lines_lost": self.gaps.lost, "lines_out_of_order": self.gaps.out_of_order,
            "lines_rejected": dict(self.rejected), "samples_rejected": dict(self.samples_rejected),
            "faults": self.faults(), "line_accounting": self.line_accounting(),
            "started_monotonic_s": self.started_s,
            **self.counters.as_dict(), "pipeline": dict(self.pipeline.stats),
            "lrf_stats": device_stats(self.lrf), "can_stats": device_stats(self.can),
            **({"slip": self.slip.summary()} if self.slip is not None else {}),
            **({"tilt_schedule": self.tilt_schedule.summary()} if self.tilt_schedule is not None else {}),
            **({"resweeps": list(self.resweeps)} if self.cfg.slip.resweep_after_m > 0 else {}),
            **({"telemetry": self.ground.summary()} if self.ground is not None else {}),
            **({} if (refined := self.refinement_summary()) is None else {"attitude_refinement": refined}),
        }
