"""``rover-bench devices``: the world and its devices on ports, one JSON line of endpoints, served
until SIGINT/SIGTERM, then stopped cleanly (for an onboard program or a real driver started by hand).

Live from power-on, as real devices are: the simulated clock starts at once, paced to the wall; the
LRF spins and answers GD/MD/ME; the AMU streams after its start command; the rover stands and the
tilt holds until they are commanded.

Pinned endpoints (``--lrf-port N --pty-dir DIR``): the LRF listens on TCP port N and the ptys are
linked as DIR/lrf, DIR/can and DIR/amu, so that a host's config names the same endpoints after the
devices are stopped and started again, as a real device keeps its address and its udev name.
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

if TYPE_CHECKING:
    from scenarios.runners.hil import HilRig

TRUTH_RECORDS = 100
"""The truth the devices command keeps per channel (nobody judges it; memory stays flat)."""


HOST = "127.0.0.1"
"""Where the devices listen (loopback only)."""


def _port_in_use(port: int) -> ConfigError:
    return ConfigError(f"--lrf-port {port}: TCP port {port} on {HOST} is in use (another program, perhaps "
                       "another `rover-bench devices`, listens there); stop it, or choose another port "
                       "(0: any free one)")


def check_lrf_port(port: int) -> None:
    """ConfigError unless the LRF's TCP port can be listened on (0 always can)."""
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds it
        try:
            probe.bind((HOST, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise _port_in_use(port) from None
            raise ConfigError(f"--lrf-port {port}: cannot listen on {HOST}:{port}: {exc.strerror}") from None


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


def serve(scenario: str, speed: float, stop: threading.Event, run_dir: Path, lrf_tcp_port: int = 0,
          pty_dir: Path | None = None) -> dict:
    """Start the rig, print the endpoints as one JSON line, pace the world until stop is set."""
    from scenarios.format.loader import load_scenario  # the world's imports (PyBullet): after the checks
    from scenarios.runners.hil import HilRig
    from scenarios.runners.onboard_plan import plan_table

    scn = load_scenario(scenario)
    rig = HilRig(scn, run_dir, speed, lrf_tcp_port=lrf_tcp_port, record_lines=False,
                 truth_records=TRUTH_RECORDS, pty_dir=pty_dir)
    try:
        endpoints = _start(rig, lrf_tcp_port)
        pinned = {} if pty_dir is None else {"pty_dir": str(pty_dir)}
        line = {"scenario": scn.name, "speed": speed, **endpoints,
                "can_interface": "slcan", "can_bitrate": 1_000_000, "amu_baud": TEXT_BAUD,
                "wheels": list(rig.wheels()),
                "plan": plan_table(scn),
                **pinned, "pty_devices": rig.devices.pty_devices()}
        print(json.dumps(line), flush=True)
        stats = rig.loop.run(stop.is_set, timeout_wall_s=float("inf"))
    finally:
        rig.close()
    return {"steps": stats.steps, "max_lag_s": stats.max_lag_s}


def cmd_devices(args: argparse.Namespace) -> int:
    """Body of the ``devices`` subcommand; returns the exit code."""
    lrf_port = getattr(args, "lrf_port", 0)
    pty_dir = getattr(args, "pty_dir", None)
    check_lrf_port(lrf_port)
    check_pty_dir(pty_dir)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with tempfile.TemporaryDirectory(prefix="rover-bench-devices-") as tmp:
            serve(args.scenario, args.speed, stop, Path(tmp), lrf_port,
                  pty_dir.absolute() if pty_dir is not None else None)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
