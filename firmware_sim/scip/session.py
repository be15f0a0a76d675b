"""One connection to the SCIP emulator: line assembly, command dispatch, its own stream and modes."""

from __future__ import annotations

import logging
from collections.abc import Callable

from estimator.protocols.samples import ScanLine
from estimator.protocols.scip import (
    BitRateStatus,
    BmCommand,
    CommandDeframer,
    CrCommand,
    GdCommand,
    HsCommand,
    IiCommand,
    LaserStatus,
    MdCommand,
    MotorSpeedStatus,
    PpCommand,
    QtCommand,
    RbCommand,
    RebootStatus,
    RsCommand,
    RtCommand,
    ScipCommandError,
    SensitivityStatus,
    SsCommand,
    Status,
    TimeStatus,
    TmCommand,
    VvCommand,
    encode_kv_reply,
    encode_reply,
    encode_timestamp,
    parse_command,
    with_checksum,
)
from firmware_sim.fault_plan import ScheduledFault
from firmware_sim.scip.sensor import ScipSensor, Stream

log = logging.getLogger(__name__)

MAX_LINE_BYTES = 256
"""A longer line is refused whole by the deframer, unanswered (the buffer stays bounded)."""


class ScipSession:
    """State of one host connection (stream, time-adjust mode, reboot arming)."""

    def __init__(self, sensor: ScipSensor, write: Callable[[bytes], None], serial: bool = True) -> None:
        self.sensor = sensor
        self._write = write
        self.serial = serial
        self._deframer = CommandDeframer(max_line=MAX_LINE_BYTES)
        self.stream: Stream | None = None
        self.pending_gets: list[GdCommand] = []
        self.scans_emitted = 0
        """Scan replies this connection's streams put on the wire (see ScipSensor.scans_emitted)."""
        self.reset()

    def reset(self) -> None:
        """Back to the power-on state of a session."""
        self.time_adjust = False
        self.rb_armed_s: float | None = None
        self.stop_stream()

    def stop_stream(self) -> None:
        """End the stream and forget waiting GD requests."""
        self._end_stream()
        self.pending_gets = []

    def _end_stream(self) -> None:
        if self.stream is not None and self.stream.ended_s is None:
            self.stream.ended_s = self.sensor.now_s()
        self.stream = None

    def close(self) -> None:
        """The connection went away (its stream ends)."""
        with self.sensor.lock:
            self._end_stream()
        self.sensor.drop(self)

    def feed(self, data: bytes) -> None:
        """Bytes from the host; every complete line (LF or CR) is answered, unless the sensor is quiet."""
        with self.sensor.lock:
            lines = self._deframer.feed(data)
            if not lines:
                return
            now = self.sensor.now_s()
            self.sensor.apply_reboots(now)
            if self.sensor.quiet(now):  # silent or booting: the lines are not heard
                log.debug("lrf quiet at %.3f s: %d command lines unheard", now, len(lines))
                return
            for line in lines:
                self._handle(line)

    def _reply(self, echo: bytes, status: str, lines: list[bytes] | None = None) -> None:
        self._write(encode_reply(echo, status, lines or []))

    def _handle(self, line: bytes) -> None:
        if self.sensor.abnormal and not line.startswith(b"RB"):
            self._reply(line, Status.ABNORMAL)
            return
        try:
            command = parse_command(line, self.sensor.rules)
        except ScipCommandError as exc:
            self._reply(line, exc.status)
            return
        handler = getattr(self, f"_do_{command.NAME.lower()}")
        handler(line, command)

    # information
    def _do_vv(self, line: bytes, command: VvCommand) -> None:
        self._write(encode_kv_reply(line, self.sensor.vv_items()))

    def _do_pp(self, line: bytes, command: PpCommand) -> None:
        self._write(encode_kv_reply(line, self.sensor.pp_items()))

    def _do_ii(self, line: bytes, command: IiCommand) -> None:
        self._write(encode_kv_reply(line, self.sensor.ii_items()))

    # laser and resets
    def _do_bm(self, line: bytes, command: BmCommand) -> None:
        if self.time_adjust:
            status: str = Status.DENIED  # SCIP 2.0 spec 8.6: in time-adjust mode the laser stays off
        elif self.sensor.faults.faults.laser_malfunction:
            status = LaserStatus.MALFUNCTION
        elif self.sensor.laser_on:
            status = LaserStatus.ALREADY_ON
        else:
            self.sensor.set_laser(True)
            status = Status.OK
        self._reply(line, status)

    def _do_qt(self, line: bytes, command: QtCommand) -> None:
        self.sensor.set_laser(False)
        self._reply(line, Status.OK)

    def _do_rs(self, line: bytes, command: RsCommand) -> None:
        self.sensor.set_laser(False)
        self.sensor.reset_timer()
        self.sensor.motor_speed = self.sensor.high_sensitivity = 0
        self.sensor.bitrate = self.sensor.config.bitrate
        self._reply(line, Status.OK)

    def _do_rt(self, line: bytes, command: RtCommand) -> None:
        self.sensor.set_laser(False)
        self.sensor.reset_timer()
        self.sensor.high_sensitivity = 0
        self._reply(line, Status.OK)

    def _do_rb(self, line: bytes, command: RbCommand) -> None:
        now = self.sensor.now_s()
        if self.rb_armed_s is not None and now - self.rb_armed_s <= self.sensor.config.reboot_window_s:
            self._reply(line, Status.OK)
            self.sensor.reboot()
            return
        self.rb_armed_s = now
        self._reply(line, RebootStatus.ARMED)

    # settings
    def _do_tm(self, line: bytes, command: TmCommand) -> None:
        code = command.code
        if code == 0:
            status: str = TimeStatus.ALREADY_IN if self.time_adjust else Status.OK
            self.time_adjust = True
            self.sensor.set_laser(False)  # spec 8.6, and the capture's BM 00 after TM2
        elif code == 2:
            status = Status.OK if self.time_adjust else TimeStatus.ALREADY_OUT
            self.time_adjust = False
        elif not self.time_adjust:
            status = TimeStatus.NOT_IN_MODE
        else:
            stamp = with_checksum(encode_timestamp(self.sensor.counter_ms(self.sensor.now_s())))
            self._reply(line, Status.OK, [stamp])
            return
        self._reply(line, status)

    def _do_ss(self, line: bytes, command: SsCommand) -> None:
        if not self.serial:
            status: str = BitRateStatus.UNSUPPORTED
        elif command.bitrate == self.sensor.bitrate:
            status = BitRateStatus.ALREADY_SET
        else:
            self.sensor.bitrate = command.bitrate
            status = Status.OK
        self._reply(line, status)

    def _do_cr(self, line: bytes, command: CrCommand) -> None:
        self._reply(line, MotorSpeedStatus.UNSUPPORTED)

    def _do_hs(self, line: bytes, command: HsCommand) -> None:
        if command.high == self.sensor.high_sensitivity:
            status: str = SensitivityStatus.ALREADY_SET
        else:
            self.sensor.high_sensitivity = command.high
            status = Status.OK
        self._reply(line, status)

    # scans
    def _do_gd(self, line: bytes, command: GdCommand) -> None:
        if not self.sensor.laser_on or self.time_adjust:
            self._reply(line, Status.DENIED)
            return
        scan = self.sensor.latest_lit_scan()
        if scan is None:
            self.pending_gets.append(command)
        else:
            self._write(self.sensor.scan_bytes(command, scan))

    _do_gs = _do_gd
    _do_ge = _do_gd

    def _do_md(self, line: bytes, command: MdCommand) -> None:
        if self.time_adjust:
            self._reply(line, Status.DENIED)
            return
        lit_here = not self.sensor.laser_on
        self.sensor.set_laser(True)
        self._reply(line, Status.OK)
        self._end_stream()
        self.stream = Stream(command, after_s=self.sensor.now_s(),
                             remaining=command.scans or None, skip=command.skip, lit_laser=lit_here)
        self.sensor.streams.append(self.stream)

    _do_ms = _do_md
    _do_me = _do_md

    def on_scan(self, scan: ScanLine, silent: ScheduledFault | None = None) -> None:
        """A new scan line exists: answer waiting GDs, stream it if due (``silent``: nothing is sent)."""
        if silent is None:
            for command in self.pending_gets:
                self._write(self.sensor.scan_bytes(command, scan))
        self.pending_gets = []
        stream = self.stream
        if stream is None or scan.t_s < stream.after_s:
            return
        if stream.countdown > 0:
            stream.countdown -= 1
            return
        stream.countdown = stream.skip
        self._stream_one(stream, scan, silent)

    def _stream_one(self, stream: Stream, scan: ScanLine, silent: ScheduledFault | None) -> None:
        remaining = 0 if stream.remaining is None else stream.remaining - 1
        if stream.remaining is not None:
            stream.remaining -= 1
            if stream.remaining <= 0:
                self._end_stream()
        if silent is None:
            self._send_scan(stream, scan, remaining)
        else:  # the stream runs on (its count too), nothing leaves the sensor
            self.sensor.fault_plan.count(silent, "scans_silenced")
        if self.stream is None and stream.lit_laser:  # spec 8.1: MD lit it, and darkens it after the N-th
            self.sensor.laser_off_unless_busy()

    def _send_scan(self, stream: Stream, scan: ScanLine, remaining: int) -> None:
        faults = self.sensor.faults
        unstable = encode_reply(stream.command.echo(remaining), Status.UNSTABLE)
        if faults.drop():
            chunks: list[bytes] = []
        elif faults.unstable_now():
            chunks = [unstable]
        else:
            reply = self.sensor.scan_bytes(stream.command, scan, remaining)
            chunks = self.sensor.plan_faults.on_wire(scan.t_s, reply, unstable)
        n = max(len(chunks), 1)  # a dropped scan was sent too: the wire lost it
        self.sensor.emitted(stream, n)
        self.scans_emitted += n
        for chunk in chunks:
            self._write(chunk)
