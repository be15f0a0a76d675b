"""``rover-bench devices``: the world and its devices on ports, one JSON line of endpoints, served
until SIGINT/SIGTERM, then stopped cleanly (for an onboard program or a real driver started by hand).

Live from power-on, as real devices are: the simulated clock starts at once, paced to the wall; the
LRF spins and answers GD/MD/ME; the AMU streams after its start command; the rover stands and the
tilt holds until they are commanded.

Pinned endpoints (``--lrf-port N --pty-dir DIR``): the LRF listens on TCP port N and the ptys are
linked as DIR/lrf, DIR/can and DIR/amu, so that a host's config names the same endpoints after the
devices are stopped and started again, as a real device keeps its address and its udev name.

Faults (``--fault FILE``, and by hand on the control port ``--control-port N``): the file's faults are
placed when the plan is armed, at the onboard's first command (its first tilt command on the CAN bus,
as in a HIL run) or at power-on (``--fault-origin``); a fault sent on the control port begins its
``start_s`` after the moment it is sent. On SIGINT/SIGTERM a last JSON line reports what each fault did.
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import signal
import socket
import tempfile
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from bench.hil.onboard_config import TEXT_BAUD
from estimator.errors import ConfigError, PortError
from firmware_sim.fault_plan import FaultEvent, FaultPlan
from scenarios.cli.devices_control import ControlServer
from scenarios.cli.devices_faults import ControlCommands, devices_problems, load_fault_file

if TYPE_CHECKING:
    from scenarios.runners.hil import HilRig

TRUTH_RECORDS = 100
"""The truth the devices command keeps per channel (nobody judges it; memory stays flat)."""


HOST = "127.0.0.1"
"""Where the devices listen (loopback only)."""


FAULT_ORIGINS = ("first-command", "power-on")
"""When the fault file's faults are placed: the onboard's first command (default) or power-on."""


def _port_in_use(port: int, option: str = "--lrf-port") -> ConfigError:
    return ConfigError(f"{option} {port}: TCP port {port} on {HOST} is in use (another program, perhaps "
                       "another `rover-bench devices`, listens there); stop it, or choose another port "
                       "(0: any free one)")


def check_lrf_port(port: int, option: str = "--lrf-port") -> None:
    """ConfigError unless a TCP port (the LRF's, the control port) can be listened on (0 always can)."""
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds it
        try:
            probe.bind((HOST, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise _port_in_use(port, option) from None
            raise ConfigError(f"{option} {port}: cannot listen on {HOST}:{port}: {exc.strerror}") from None


def check_pty_dir(folder: Path | None) -> None:
    """ConfigError unless ``folder`` (the --pty-dir option) is an existing folder this user can write."""
    if folder is None:
        return
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist (create it first)"
        raise ConfigError(f"--pty-dir {folder}: {what}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"--pty-dir {folder}: the folder is not writable")


def _start(rig: HilRig, lrf_tcp_port: int) -> dict[str, str]:
    """Open the rig's ports; a TCP port taken since it was checked is refused as bad input."""
    try:
        return rig.start()
    except PortError as exc:
        cause = exc.__cause__
        if isinstance(cause, OSError) and cause.errno == errno.EADDRINUSE:
            raise _port_in_use(lrf_tcp_port) from exc
        raise


def _arm_at(rig: HilRig, plan: FaultPlan, origin: str) -> None:
    """Arm the plan at power-on (now) or at the onboard's first command (the rig's tilt hook, chained)."""
    if origin == "power-on":
        plan.arm(rig.bench.world.clock.t_s)
        return
    before = rig.tilt.on_first_command

    def first_command(t_s: float) -> None:
        if before is not None:
            before(t_s)
        plan.arm(t_s)  # once: a later arm (the rig's own) is ignored

    rig.tilt.on_first_command = first_command


def _check_wheels(rig: HilRig, faults: list[FaultEvent], fault_file: Path | None) -> None:
    """ConfigError for a fault file's wheel the scenario's rover has not (nothing is open yet)."""
    problems = devices_problems(faults, "faults", rig.wheels())
    if problems:
        from estimator.validation import format_problems

        raise ConfigError(format_problems(str(fault_file), problems))


def serve(scenario: str, speed: float, stop: threading.Event, run_dir: Path, lrf_tcp_port: int = 0,
          pty_dir: Path | None = None, faults: list[FaultEvent] | None = None,
          fault_file: Path | None = None, fault_origin: str = "first-command",
          control_port: int = 0) -> dict:
    """Start the rig and the control port, print the endpoints as one JSON line, pace the world until
    stop is set; returns the last line's content (what each fault did)."""
    from scenarios.format.loader import load_scenario  # the world's imports (PyBullet): after the checks
    from scenarios.runners.hil import HilRig
    from scenarios.runners.onboard_plan import plan_table

    scn = load_scenario(scenario)
    rig = HilRig(scn, run_dir, speed, lrf_tcp_port=lrf_tcp_port, record_lines=False,
                 truth_records=TRUTH_RECORDS, pty_dir=pty_dir)
    control: ControlServer | None = None
    try:
        _check_wheels(rig, faults or [], fault_file)
        plan = rig.devices.fault_plan
        plan.schedule(faults or [])
        with rig.lock:  # the world's faults act too: from the file, or injected on the control port
            rig.bench.world.faults = plan
        clock = rig.bench.world.clock
        control = _control(ControlCommands(plan, lambda: clock.t_s, rig.wheels()), control_port)
        endpoints = _start(rig, lrf_tcp_port)
        _arm_at(rig, plan, fault_origin)
        pinned = {} if pty_dir is None else {"pty_dir": str(pty_dir)}
        line = {"scenario": scn.name, "speed": speed, **endpoints,
                "can_interface": "slcan", "can_bitrate": 1_000_000, "amu_baud": TEXT_BAUD,
                "wheels": list(rig.wheels()),
                "plan": plan_table(scn),
                **pinned, "pty_devices": rig.devices.pty_devices(),
                "control": control.endpoint, "fault_origin": fault_origin,
                "faults_scheduled": len(plan.pending) + len(plan.faults)}
        print(json.dumps(line), flush=True)
        stats = rig.loop.run(stop.is_set, timeout_wall_s=float("inf"))
        return {"stopped": True, "t_s": round(clock.t_s, 6), "origin_s": plan.origin_s,
                "faults": plan.report(), "steps": stats.steps, "max_lag_s": stats.max_lag_s}
    finally:
        if control is not None:
            control.stop()
        rig.close()


def _control(commands: ControlCommands, port: int) -> ControlServer:
    """The control port, started; a port taken since it was checked is refused as bad input."""
    try:
        return ControlServer(commands, HOST, port).start()
    except PortError as exc:
        cause = exc.__cause__
        if isinstance(cause, OSError) and cause.errno == errno.EADDRINUSE:
            raise _port_in_use(port, "--control-port") from exc
        raise


def check_ports(lrf_port: int, control_port: int) -> None:
    """ConfigError unless both TCP ports can be listened on, and are not one port."""
    check_lrf_port(lrf_port)
    check_lrf_port(control_port, "--control-port")
    if lrf_port and lrf_port == control_port:
        raise ConfigError(f"--control-port {control_port}: the same port as --lrf-port; choose another "
                          "(0: any free one)")


def cmd_devices(args: argparse.Namespace) -> int:
    """Body of the ``devices`` subcommand; returns the exit code."""
    lrf_port = getattr(args, "lrf_port", 0)
    control_port = getattr(args, "control_port", 0)
    pty_dir = getattr(args, "pty_dir", None)
    fault_file = getattr(args, "fault", None)
    check_ports(lrf_port, control_port)
    check_pty_dir(pty_dir)
    faults = load_fault_file(fault_file) if fault_file is not None else []
    stop = threading.Event()
    stopped_by: list[str] = []

    def on_signal(signum: int, frame: object) -> None:
        stopped_by.append(signal.Signals(signum).name)
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with tempfile.TemporaryDirectory(prefix="rover-bench-devices-") as tmp:
            last = serve(args.scenario, args.speed, stop, Path(tmp), lrf_port,
                         pty_dir.absolute() if pty_dir is not None else None, faults, fault_file,
                         getattr(args, "fault_origin", "first-command"), control_port)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print(json.dumps({**last, "stopped_by": stopped_by[0] if stopped_by else None}), flush=True)
    return 0
