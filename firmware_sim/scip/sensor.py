"""The UXM-30LX-EW emulator: the sensor's shared state (laser, timer) and the session of each connection.

Scheduled faults (``fault_plan``, target ``lrf``) act here and in the sessions: see
firmware_sim/scip/lrf_faults.py for what each kind does on the wire and when.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from estimator.protocols.samples import (
    LRF_DMIN_MM,
    LRF_FIRST_STEP,
    LRF_FRONT_STEP,
    LRF_LAST_STEP,
    LRF_SCAN_RPM,
    LRF_STEPS_PER_REV,
    ScanLine,
)
from estimator.protocols.scip import (
    TIMESTAMP_MOD,
    UXM_RULES,
    CommandRules,
    GdCommand,
    MdCommand,
    encode_scan_reply,
)
from estimator.validation import BadValueError, Problem, Validated, custom, integer, number, show
from firmware_sim.backends import LrfBackend
from firmware_sim.fault_plan import FaultPlan, ScheduledFault
from firmware_sim.faults import ScipFaults, ScipFaultState
from firmware_sim.scip.data import scan_values
from firmware_sim.scip.lrf_faults import LrfFaults

if TYPE_CHECKING:
    from firmware_sim.scip.session import ScipSession  # the session imports the sensor


STREAMS_KEPT = 1000
"""Streams remembered with their counts (a run re-arms its stream a few times; a soak stays bounded)."""


def _line(value: Any) -> str:
    """One line of ASCII text (what the sensor answers in VV/PP/II)."""
    if not isinstance(value, str) or not value.isascii() or "\n" in value:
        raise BadValueError(f"{show(value)} is not allowed; allowed: one line of ASCII text")
    return value


def _text(default: str) -> Any:
    return custom(default, _line, schema={"type": "string"})


@dataclass(frozen=True)
class ScipSensorConfig(Validated):
    """What the sensor says about itself (UXM-30LX-EW values of SCIP.md) and how its counter starts."""

    model: str = _text("UXM-30LX-EW(Hokuyo Automatic Co.,Ltd.)")
    serial: str = _text("H0909106")
    vendor: str = _text("Hokuyo Automatic Co.,Ltd.")
    product: str = _text("SOKUIKI Sensor Tough-URG UXM-30LX-EW")
    firmware: str = _text("0.3.01(11/Mar./2010)")
    dmin_mm: int = integer(LRF_DMIN_MM, 0)
    dmax_mm: int = integer(100000, 1)
    ares: int = integer(LRF_STEPS_PER_REV, 1)
    amin: int = integer(LRF_FIRST_STEP, 0, 9999)
    amax: int = integer(LRF_LAST_STEP, 0, 9999)
    afrt: int = integer(LRF_FRONT_STEP, 0, 9999)
    scan_rpm: int = integer(LRF_SCAN_RPM, 1)
    mesm: str = _text("STANDARD(max:100000[mm])")
    sbps: str = _text("USB Full Speed")
    boot_counter_ms: int = integer(0, 0, TIMESTAMP_MOD - 1)
    bitrate: int = integer(115200, 1)
    reboot_window_s: float = number(1.0, 0.0, None, lo_open=True)
    boot_s: float = number(1.5, 0.0, 60.0, doc="after a scheduled reboot (power cycle) the sensor hears and "
                           "sends nothing for this long (assumed: no boot time is published for the UXM)")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The front step lies in the measured range."""
        lo, front, hi = values["amin"], values["afrt"], values["amax"]
        if not lo <= front <= hi:
            return [("afrt", f"{front!r} is out of range; allowed {lo} <= value <= {hi} (amin..amax)")]
        return []

    def rules(self) -> CommandRules:
        """The command parser's limits for this sensor."""
        return CommandRules(amin=self.amin, amax=self.amax, bitrates=UXM_RULES.bitrates)


@dataclass
class Stream:
    """One MD/MS/ME request being served."""

    command: MdCommand
    after_s: float
    remaining: int | None
    skip: int
    countdown: int = 0
    lit_laser: bool = False
    """The MD itself switched the laser on (it was off): it switches it off after its last scan."""
    emitted: int = 0
    """Scan replies this stream put on the wire (see ScipSensor.scans_emitted)."""
    ended_s: float | None = None
    """The sensor's time when the stream ended (QT, RS, RT, its last scan, another MD, a reboot, the
    connection closed... for a scheduled reboot: the tick that applied it), None while it runs."""


class ScipSensor:
    """One emulated sensor; any number of endpoints (TCP, pty) connect sessions to it."""

    def __init__(self, backend: LrfBackend, config: ScipSensorConfig | None = None,
                 faults: ScipFaults | None = None, fault_plan: FaultPlan | None = None) -> None:
        self.backend = backend
        self.config = config or ScipSensorConfig()
        self.rules = self.config.rules()
        self.faults = ScipFaultState(faults or ScipFaults())
        self.fault_plan = fault_plan if fault_plan is not None else FaultPlan()
        self.plan_faults = LrfFaults(self.fault_plan, self.config.dmin_mm, self.config.boot_s)
        self.on_reboot: list[Callable[[float, float], None]] = []
        """Called as ``cb(reboot_s, ready_s)`` after a scheduled reboot: the simulated time of the power
        cycle and the time the sensor answers again. From the thread that ticks the sensor, outside its
        lock (the ports drop their connections here, as a real sensor's do)."""
        self._announce: list[ScheduledFault] = []
        self.streams: deque[Stream] = deque(maxlen=STREAMS_KEPT)
        """Every stream (MD/MS/ME answered 00) in the order they began, the latest STREAMS_KEPT."""
        self.scans_emitted = 0
        """Scan replies the sensor's streams (MD/MS/ME, every session) put on the wire: one per scan
        a stream served, whether the wire then dropped, cut or flipped it or it was answered 0M, and one
        more for the second copy of a duplicated scan; not the scans a silence swallowed, nor any after
        a reboot ended the stream, nor GD answers."""
        self.lock = threading.RLock()
        self.sessions: list[ScipSession] = []
        self.laser_on = False
        self.laser_on_s = 0.0
        self.abnormal = False
        self.reboots = 0
        self.motor_speed = 0
        self.high_sensitivity = 0
        self.bitrate = self.config.bitrate
        self._timer_zero_ms = -self.config.boot_counter_ms
        self._last_scan_s = float("-inf")

    def streaming(self) -> bool:
        """Whether a stream (MD/MS/ME) is being served now."""
        with self.lock:
            return any(stream.ended_s is None for stream in self.streams)

    def now_s(self) -> float:
        """The sensor's idea of now: the backend's simulated time."""
        return self.backend.now_s()

    def counter_ms(self, t_s: float) -> int:
        """The sensor's 24-bit millisecond counter at simulated time t_s."""
        return (round(t_s * 1000.0) - self._timer_zero_ms) % TIMESTAMP_MOD

    def connect(self, write: Callable[[bytes], None], serial: bool = True) -> ScipSession:
        """A new session for a connection (the endpoint's SessionFactory)."""
        from firmware_sim.scip.session import ScipSession

        session = ScipSession(self, write, serial=serial)
        with self.lock:
            self.sessions.append(session)
        return session

    def tcp_factory(self) -> Callable[[Callable[[bytes], None]], ScipSession]:
        """SessionFactory for a TCP endpoint (no serial bit rate there)."""
        return lambda write: self.connect(write, serial=False)

    def drop(self, session: ScipSession) -> None:
        """Forget a closed session."""
        with self.lock:
            if session in self.sessions:
                self.sessions.remove(session)

    def set_laser(self, on: bool) -> None:
        """Light or darken the laser; darkening stops every stream."""
        with self.lock:
            if on and not self.laser_on:
                self.laser_on_s = self.now_s()
            self.laser_on = on
            if not on:
                for s in self.sessions:
                    s.stop_stream()

    def laser_off_unless_busy(self) -> None:
        """Darken the laser once an MD of N scans is done, unless another session streams or waits."""
        with self.lock:
            if not any(s.stream is not None or s.pending_gets for s in self.sessions):
                self.set_laser(False)

    def reset_timer(self) -> None:
        """Set the millisecond counter to zero now (RS, RT, reboot)."""
        self._timer_zero_ms = round(self.now_s() * 1000.0)

    def reboot(self, t_s: float | None = None) -> None:
        """Reboot at t_s (default now): laser off, streams stop; timer, speed, sensitivity, bit rate reset."""
        with self.lock:
            self.set_laser(False)
            if t_s is None:
                self.reset_timer()
            else:
                self._timer_zero_ms = round(t_s * 1000.0)
            self.motor_speed = self.high_sensitivity = 0
            self.bitrate = self.config.bitrate
            self.abnormal = False
            self.reboots += 1
            for s in self.sessions:
                s.reset()

    def rotation_s(self) -> float:
        """One pan rotation: a scan is complete (and sent) this long after its step 0."""
        return 60.0 / self.config.scan_rpm

    def tick(self, now_s: float) -> None:
        """Deliver every scan line completed since the last tick; scheduled reboots happen in between."""
        with self.lock:
            if self.laser_on:
                self._deliver_scans()
            self.apply_reboots(now_s)
            if not self.laser_on:
                self._last_scan_s = max(self._last_scan_s, now_s - 1.0)
            due, self._announce = self._announce, []
        for fault in due:
            for callback in list(self.on_reboot):
                callback(fault.begin_s, fault.begin_s + self.config.boot_s)

    def _deliver_scans(self) -> None:
        for scan in self.backend.scans_after(self._last_scan_s):
            sent_s = scan.t_s + self.rotation_s()
            self.apply_reboots(sent_s)  # a scan complete after a power cut is never sent
            if not self.laser_on:
                return
            self._last_scan_s = max(self._last_scan_s, scan.t_s)
            if scan.t_s < self.laser_on_s:
                continue
            silent = self.plan_faults.silent(sent_s)
            for s in list(self.sessions):
                s.on_scan(scan, silent)

    def apply_reboots(self, t_s: float) -> None:
        """Power-cycle the sensor for every scheduled reboot due by t_s, at its own time (counted)."""
        with self.lock:
            for fault in self.plan_faults.reboots_due(t_s):
                self.reboot(fault.begin_s)
                self.fault_plan.count(fault, "reboots")
                self._announce.append(fault)

    def quiet(self, t_s: float) -> bool:
        """Silent or booting at t_s: nothing is sent, commands are not heard."""
        return self.plan_faults.quiet(t_s)

    def emitted(self, stream: Stream, n: int) -> None:
        """Count n scan replies a stream put on the wire."""
        stream.emitted += n
        self.scans_emitted += n

    def latest_lit_scan(self) -> ScanLine | None:
        """The newest scan measured with the laser on, or None."""
        scan = self.backend.latest_scan()
        if scan is None or not self.laser_on or scan.t_s < self.laser_on_s:
            return None
        return scan

    def scan_bytes(self, command: GdCommand | MdCommand, scan: ScanLine, remaining: int = 0) -> bytes:
        """Encoded reply carrying one scan (MD: with the remaining count), with the data faults applied."""
        measured = self.plan_faults.measure(scan)
        ranges, intensities = scan_values(measured.line, command)
        self.plan_faults.count_measured(measured, command)
        reply = encode_scan_reply(command, self.counter_ms(scan.t_s), ranges, intensities, remaining)
        return self.faults.corrupt(reply)

    def pp_items(self) -> list[tuple[str, str]]:
        """PP keys and values."""
        c = self.config
        return [("MODL", c.model), ("DMIN", str(c.dmin_mm)), ("DMAX", str(c.dmax_mm)),
                ("ARES", str(c.ares)), ("AMIN", str(c.amin)), ("AMAX", str(c.amax)),
                ("AFRT", str(c.afrt)), ("SCAN", str(c.scan_rpm))]

    def vv_items(self) -> list[tuple[str, str]]:
        """VV keys and values."""
        c = self.config
        return [("VEND", c.vendor), ("PROD", c.product), ("FIRM", c.firmware), ("PROT", "SCIP 2.0"),
                ("SERI", c.serial)]

    def ii_items(self) -> list[tuple[str, str]]:
        """II keys and values (TIME: six hex digits of the counter now)."""
        c = self.config
        stat = "Sensor is in abnormal state." if self.abnormal else "Sensor works well."
        return [("MODL", c.model), ("LASR", "ON" if self.laser_on else "OFF"),
                ("SCSP", f"Initial({c.scan_rpm}[rpm])"), ("MESM", c.mesm), ("SBPS", c.sbps),
                ("TIME", f"{self.counter_ms(self.now_s()):06X}"), ("STAT", stat)]
