"""A run's telemetry side: the recording (OUT/recording.mcap), the onboard's downlink received and
recorded, the bench-only packets (truth, progress, verdict) sent and recorded, and the command key.

The onboard sends its telemetry to this recorder's UDP port and to the ground tools named with
``telemetry_to`` (``rover-bench run --telemetry-to HOST:PORT``); the bench-only packets go to the
same ground tools. Commands for the onboard go to the run's relay port (``--command-port``, written
to OUT/endpoints.json), which records them and passes them on to the onboard's own command port.
Raw device traffic comes in through the emulators' port tap (``raw``).

Link faults (``use_faults``: the run's plan, scenarios.runners.link_faults): the onboard then sends to
this recorder alone, which relays each datagram to the ground tools after the plan's drops and reorders
(the recorder and the ground tools see the same faulted downlink), and ground commands wait out the
plan's uplink delay in the command relay.

Scheduled commands (``use_commands``: a scenario's ``[[commands]]``, scenarios.runners.link_commands):
the watch thread sends each one, signed with the run's key, to the command relay when it is due, the
recorder matches the onboard's reply to it, and ``close`` writes each one's record into the recording
(metadata ``scheduled_command NNN``); ``command_metrics`` and ``telemetry_summary`` carry them to the
result.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from estimator.errors import ConfigError, PacketError, PortError
from estimator.protocols import recording as rc
from estimator.protocols.endpoints import parse_endpoint
from estimator.protocols.telemetry import (
    SCENARIO_STATES,
    SequenceCounter,
    TelemetryGate,
    decode_packet,
    encode_packet,
    split_packets,
)
from estimator.protocols.telemetry.document import markdown
from estimator.protocols.telemetry.gate import signing_secret
from estimator.protocols.telemetry.keys import KeyRing, load_key_file
from firmware_sim.fault_plan import FaultPlan
from scenarios.format.commands import ScheduledCommand
from scenarios.runners.link_commands import REPLY_APID, CommandSchedule, metrics_of
from scenarios.runners.link_faults import DelayLine, LinkFaults, has_link_faults

log = logging.getLogger(__name__)
RECORDING_FILE = "recording.mcap"
KEY_FILE = "command.key"
ENDPOINTS_FILE = "endpoints.json"
"""OUT/endpoints.json: the run's command relay (send commands here) and its telemetry recorder."""
TRUTH_PERIOD_S = 0.1
"""sim_truth packets every 0.1 s of simulated time."""
PROGRESS_PERIOD_S = 1.0
MAX_DATAGRAM = 65535
"""A datagram is read whole (a longer one than any packet is refused by the gate, not cut short)."""
RECEIVE_BUFFER_BYTES = 1 << 22
"""The recorder's socket receive buffer asked for (the kernel caps it at net.core.rmem_max): a burst of
the downlink waits there while the recorder writes, instead of being lost."""
ONBOARD_HOST = "127.0.0.1"
"""The onboard's downlink comes from loopback (its socket binds 127.0.0.1 for loopback destinations)."""
QUIET_S = 2.0
SCHEDULED_COMMAND = "scheduled_command"
"""Name of the recording's metadata records of the scheduled commands (``scheduled_command 000``...)."""
MAX_DELAYED_BYTES = 1 << 20
"""Commands held back by an uplink-delay fault at most (1 MiB, some 10,000 commands); beyond, dropped
and counted (commands_dropped)."""
"""After this long without downlink (wall clock) a step back in device time is a restarted onboard."""
_STATE = {v: k for k, v in SCENARIO_STATES.items()}


def truth_since(truth: Any, t0_s: float) -> list[tuple[float, dict]]:
    """sim_truth field values of a truth log's rover records from t0_s on, one per TRUTH_PERIOD_S."""
    ch = truth.channel("rover", since_s=t0_s) if "rover" in truth.names else None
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


def write_key(path: Path) -> Path:
    """A fresh random 32-byte command key as hex (key id 0), readable by the owner only (0600, even over
    a file that was there), checked as every reader checks it."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as f:
        os.fchmod(f.fileno(), 0o600)
        f.write(os.urandom(32).hex() + "\n")
    load_key_file(path)
    return path


class RunLink:
    """Recorder and bench-side sender of one run; ``close`` finishes the recording."""

    def __init__(self, out_dir: Path, scenario: str, telemetry_to: Sequence[tuple[str, int]] = (),
                 command_port: int = 0, key_file: Path | None = None) -> None:
        self.out_dir = Path(out_dir)
        self.link_faults: LinkFaults | None = None
        """The run's link faults (None: the onboard sends straight to the recorder and the ground tools)."""
        self._delay: DelayLine | None = None
        self.key_file = None if key_file is None else Path(key_file).resolve()
        if self.key_file is not None:
            try:
                load_key_file(self.key_file)
            except ConfigError as exc:
                raise ConfigError(f"--key-file {key_file}: {exc}") from None
        self.gate = TelemetryGate(None)
        """The recorder's checks of each downlink packet: bounds; with the onboard's key (``use_key_file``)
        tag and replay too."""
        self.telemetry_refused: dict[str, int] = {}
        """Datagrams refused (not recorded) by reason, once the key is in use: bad_tag, no_tag, ..."""
        self._bench_key: bytes | None = None
        self._ring: KeyRing | None = None
        self.commands: CommandSchedule | None = None
        """The scenario's scheduled commands (``use_commands``; None: none)."""
        self.scenario = scenario[:32]
        self.recorder = rc.RecordingWriter(self.out_dir / RECORDING_FILE, markdown())
        self.targets = list(telemetry_to)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.seq = SequenceCounter()
        self.received = 0
        self.received_bad = 0
        self.arrived = 0
        """Downlink datagrams that reached the recorder (``received``: those recorded, after link faults)."""
        self._stop = threading.Event()
        self.relay = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.relay.bind(("127.0.0.1", command_port))
        except OSError as exc:
            self.relay.close()
            self.sock.close()
            self.recorder.close()
            raise PortError(f"command relay: cannot bind 127.0.0.1:{command_port}: {exc}") from exc
        self.relay.settimeout(0.1)
        self.commands_relayed = 0
        self._count_lock = threading.Lock()
        self.commands_dropped = 0
        self._delayed_bytes = 0
        self._onboard_command: tuple[str, int] | None = None
        (self.out_dir / ENDPOINTS_FILE).write_text(json.dumps({
            "command": f"127.0.0.1:{self.relay.getsockname()[1]}",
            "recorder": self.onboard_send_to[0]}) + "\n", encoding="utf-8")
        self._thread = threading.Thread(target=self._serve, args=(self.sock, self._downlink, True),
                                        name="run-link-listen", daemon=True)
        self._thread.start()
        self._relay_thread = threading.Thread(target=self._serve, args=(self.relay, self._relay),
                                              name="run-link-relay", daemon=True)
        self._relay_thread.start()
        self._watch: threading.Thread | None = None
        self.last_t_s = 0.0
        """Latest simulated time fed (the verdict's packet time)."""
        self._last_truth_s = -1.0
        self._next_progress_s = 0.0

    def use_key_file(self, path: Path, option: str = "the run's key file") -> Path:
        """The key the run's onboard was given (called before it starts): the recorder verifies every
        downlink packet with it from now on and tags the bench-only packets it sends; returns the path."""
        try:
            ring = load_key_file(path)
        except ConfigError as exc:
            raise ConfigError(f"{option} {path}: {exc}") from None
        self.key_file = Path(path).resolve()
        self.gate = TelemetryGate(ring, quiet_s=QUIET_S)
        self._bench_key = signing_secret(ring)
        self._ring = ring
        return self.key_file

    def use_faults(self, plan: FaultPlan, sim_time: Callable[[], float], speed: float = 1.0) -> bool:
        """Apply the plan's link faults (before the onboard's config is written: its downlink then goes
        to the recorder alone, which relays it); sim_time: the run's simulated clock. False (nothing
        changes) when the plan has no link fault."""
        if not has_link_faults(plan):
            return False
        self.link_faults = LinkFaults(plan, sim_time, speed)
        if self._delay is None:
            self._delay = DelayLine()
        return True

    def use_commands(self, commands: Sequence[ScheduledCommand], sim_time: Callable[[], float],
                     origin: Callable[[], float | None], speed: float = 1.0) -> bool:
        """Send these commands, each ``at_s`` after ``origin()`` on the simulated clock, through the relay
        (from the watch thread, signed with the key of ``use_key_file``); False when there are none."""
        if not commands:
            return False
        self.commands = CommandSchedule(commands, self.relay.getsockname(), sim_time, origin, speed)
        return True

    def command_metrics(self) -> dict[str, float]:
        """The scheduled commands' metrics (commands_scheduled, commands_accepted, command_held_max_s...)."""
        return metrics_of(()) if self.commands is None else self.commands.metrics()

    @property
    def onboard_send_to(self) -> list[str]:
        """Where the onboard should send its telemetry: this recorder, then the ground tools."""
        host, port = self.sock.getsockname()
        if self.link_faults is not None:  # the recorder relays the faulted downlink to the ground tools
            return [f"{host}:{port}"]
        return [f"{host}:{port}", *(f"{h}:{p}" for h, p in self.targets)]

    def _serve(self, sock: socket.socket, handle: Callable[[bytes], None], downlink: bool = False) -> None:
        """Hand every datagram on sock to handle until the link stops or the socket closes; with a key, a
        downlink datagram from a host other than the onboard's (loopback 127.0.0.1) is refused."""
        buf = memoryview(bytearray(MAX_DATAGRAM))    # one buffer: no 64 KiB allocation per datagram
        while not self._stop.is_set():
            try:
                n, source = sock.recvfrom_into(buf)
            except TimeoutError:
                continue
            except OSError:
                return
            data = bytes(buf[:n])
            if downlink and self.gate.authenticated and source[0] != ONBOARD_HOST:
                self.arrived += 1
                self._refuse("wrong_source", f"a datagram from {source[0]}:{source[1]}")
                continue
            handle(data)

    def _refuse(self, reason: str, text: str) -> None:
        """One downlink datagram not recorded: counted by reason, the first of each reason logged."""
        if reason not in self.telemetry_refused:
            log.warning("recorder: telemetry refused (%s), not recorded: %s", reason, text)
        self.telemetry_refused[reason] = self.telemetry_refused.get(reason, 0) + 1

    def _downlink(self, data: bytes) -> None:
        """One datagram of the onboard's downlink arrived: through the link faults, if any."""
        if not self._telemetry(data):           # refused before the link faults: never relayed, no draw
            return
        faults = self.link_faults
        if faults is None:
            self._record(data)
            return
        for datagram in faults.downlink(data):
            self._record(datagram)
            self._to_ground(datagram)

    def _to_ground(self, data: bytes) -> None:
        """Pass a downlink datagram on to the ground tools (the relay of a faulted link)."""
        for target in self.targets:
            try:
                self.sock.sendto(data, target)
            except OSError as exc:
                log.debug("downlink relay to %s: %s", target, exc)

    def _telemetry(self, data: bytes) -> bool:
        """One datagram of the onboard's downlink: counted and checked; False if refused. Without the
        run's key a bad packet is recorded anyway (the recording keeps what was on the link); with it, a
        packet that fails the gate (bad_tag, no_tag, replayed, out_of_bounds...) is refused and counted
        instead: a forged packet never enters the recording."""
        self.arrived += 1
        try:
            if not self.gate.authenticated:         # as before: one packet per datagram, counted if bad
                self.gate.check(data)
            for packet in split_packets(data) if self.gate.authenticated else ():
                self.gate.check(packet, time.monotonic())
        except PacketError as exc:
            self.received_bad += 1
            if self.gate.authenticated:
                self._refuse(exc.reason, str(exc))
                return False
        return True

    def _record(self, data: bytes) -> None:
        """One downlink datagram onto /telemetry (``received`` counts them); a reply to a scheduled command
        is matched to it."""
        self.received += 1
        self.recorder.add(rc.TELEMETRY, data)
        if self.commands is not None and self.commands.waiting:
            self._match_replies(self.commands, data)

    @staticmethod
    def _match_replies(commands: CommandSchedule, data: bytes) -> None:
        """The command_reply packets of a recorded datagram, each matched to its scheduled command."""
        try:
            for packet in split_packets(data):
                if len(packet) >= 2 and ((packet[0] & 0x07) << 8 | packet[1]) == REPLY_APID:
                    reply = decode_packet(packet)
                    commands.reply({**reply.values, "t_s": reply.t_s})
        except PacketError as exc:  # a damaged datagram: recorded as it came, no reply read from it
            log.debug("reply match: %s", exc)

    def telemetry_summary(self) -> dict[str, Any]:
        """The recorder's downlink accounting for result.json: received, recorded, refused by reason."""
        out = {"authenticated": self.gate.authenticated, "received": self.arrived,
               "recorded": self.received, "refused": dict(sorted(self.telemetry_refused.items())),
               "sender_restarts": self.gate.restarts}
        return out if self.commands is None else {**out, "commands": self.commands.report()}

    def _relay(self, data: bytes) -> None:
        """A command to the run's relay port: recorded on /commands, passed on to the onboard's port."""
        self.command(data)
        if self.commands is not None:
            self.commands.arrived(data)
        target = self._onboard_command or self._read_onboard_command()
        if target is None:
            self.commands_dropped += 1
            log.warning("command relay: the onboard's command port is not known yet; dropped")
            return
        delay = 0.0 if self.link_faults is None else self.link_faults.uplink_delay_wall_s()
        if delay > 0 and self._delay is not None:
            with self._count_lock:
                held = self._delayed_bytes + len(data) <= MAX_DELAYED_BYTES
                if held:
                    self._delayed_bytes += len(data)
                else:
                    self.commands_dropped += 1
            if not held:  # a flood while the uplink is delayed: the delay line stays bounded in bytes
                log.warning("command relay: %d bytes already held back by the uplink delay; dropped",
                            self._delayed_bytes)
                return
            self._delay.put(delay, lambda: self._release(data, target))
        else:
            self._pass_on(data, target)

    def _release(self, data: bytes, target: tuple[str, int]) -> None:
        """A command held back by the uplink delay goes on now."""
        with self._count_lock:
            self._delayed_bytes -= len(data)
        self._pass_on(data, target)

    def _pass_on(self, data: bytes, target: tuple[str, int]) -> None:
        with self._count_lock:  # counted before it leaves: the relay and the delay thread both pass on
            self.commands_relayed += 1
        if self.commands is not None:  # stamped before it leaves: the reply may come back at once
            self.commands.relayed(data)
        try:
            self.relay.sendto(data, target)
        except OSError as exc:  # the relay thread must outlive one failed send
            with self._count_lock:
                self.commands_relayed -= 1
                self.commands_dropped += 1
            log.warning("command relay to %s failed: %s; dropped", target, exc)

    def _read_onboard_command(self) -> tuple[str, int] | None:
        try:
            path = self.out_dir / "onboard" / ENDPOINTS_FILE
            text = json.loads(path.read_text(encoding="utf-8"))["command"]
        except (OSError, ValueError, KeyError, TypeError):
            return None
        if not text:
            return None
        self._onboard_command = parse_endpoint(text, "the onboard's endpoints file: command")
        return self._onboard_command

    def raw(self, port: str, direction: str, data: bytes) -> None:
        """Port tap: raw device traffic onto its channel (ports other than lrf/can are ignored)."""
        if port in rc.RAW_PORTS:
            self.recorder.add(rc.raw_topic(port, direction), data)

    def command(self, data: bytes) -> None:
        """Record a command sent up to the onboard."""
        self.recorder.add(rc.COMMANDS, data)

    def bench(self, name: str, t_s: float, values: dict[str, Any]) -> bytes:
        """Encode, record and send one bench-only packet."""
        raw = encode_packet(name, t_s, values, self.seq.next(name), self._bench_key)
        self.recorder.add(rc.TRUTH if name == "sim_truth" else rc.BENCH, raw)
        for target in self.targets:
            try:
                self.sock.sendto(raw, target)
            except OSError as exc:
                log.debug("bench packet to %s: %s", target, exc)
        return raw

    def progress(self, state: str, elapsed_s: float, duration_s: float) -> None:
        """One scenario_progress packet."""
        self.bench("scenario_progress", elapsed_s, {"scenario": self.scenario, "state": _STATE[state],
                                                    "elapsed_s": elapsed_s, "duration_s": duration_s})

    def watch(self, sim_time: Callable[[], float], truth: Callable[[float], list[tuple[float, dict]]],
              duration_s: float) -> None:
        """Start a thread sending truth (every TRUTH_PERIOD_S of sim time) and progress (1 Hz)."""
        def run() -> None:
            while not self._stop.wait(0.05):
                self.feed(sim_time(), truth, duration_s)
                if self.commands is not None:
                    self.commands.tick(self._ring)
        self._watch = threading.Thread(target=run, name="run-link-watch", daemon=True)
        self._watch.start()

    def feed(self, t_s: float, truth: Callable[[float], list[tuple[float, dict]]], duration_s: float) -> None:
        """At simulated time t_s: the truth records due since the last sent, and progress once a second.

        The watch thread calls it in HIL mode; the direct runner from its stepping loop."""
        self.last_t_s = t_s
        if t_s >= self._last_truth_s + TRUTH_PERIOD_S:
            for t, values in truth(self._last_truth_s + TRUTH_PERIOD_S - 1e-9):
                self.bench("sim_truth", t, values)
                self._last_truth_s = t
        if t_s >= self._next_progress_s:
            self.progress("running", t_s, duration_s)
            self._next_progress_s = t_s + PROGRESS_PERIOD_S

    def verdict(self, t_s: float, passed: bool, criteria: Sequence[tuple[bool, float, str]]) -> None:
        """The verdict and one packet per criterion (passed, measured value, text)."""
        failed = sum(not ok for ok, _, _ in criteria)
        self.bench("scenario_verdict", t_s, {"scenario": self.scenario, "passed": int(passed),
                                             "criteria": len(criteria), "failed": failed})
        for i, (ok, measured, text) in enumerate(criteria):
            clean = text.encode("ascii", "replace")[:96].decode("ascii")
            self.bench("scenario_criterion", t_s, {"index": i, "passed": int(ok), "measured": measured,
                                                   "text": clean})

    def stop_watch(self) -> None:
        """Stop the truth/progress thread (the listener goes on until close)."""
        if self._watch is not None:
            self._stop.set()
            self._watch.join()
            self._watch = None
            self._stop.clear()

    def close(self) -> None:
        """Stop the threads, close the socket, finish the recording (idempotent)."""
        self.stop_watch()
        self.progress("done", self.last_t_s, self.last_t_s)
        self._stop.set()
        self._thread.join()
        self._relay_thread.join()
        if self._delay is not None:
            self._delay.close()
            self._delay = None
        if self.link_faults is not None:
            for datagram in self.link_faults.flush():
                self._record(datagram)
                self._to_ground(datagram)
        if self.commands is not None:
            for record in self.commands.report():
                values = {k: v if isinstance(v, str) else json.dumps(v) for k, v in record.items()}
                self.recorder.metadata(f"{SCHEDULED_COMMAND} {record['index']:03d}", values)
            self.commands.close()
        self.sock.close()
        self.relay.close()
        self.recorder.close()
