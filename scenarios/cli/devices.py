"""``rover-bench devices``: the world and its devices on ports, one JSON line of endpoints, served
until SIGINT/SIGTERM, then stopped cleanly (for an onboard program or a real driver started by hand)."""

from __future__ import annotations

import argparse
import json
import signal
import tempfile
import threading
from pathlib import Path

from scenarios.format.loader import load_scenario
from scenarios.runners.hil import HilRig
from scenarios.runners.onboard_plan import plan_table


def serve(scenario: str, speed: float, stop: threading.Event, run_dir: Path, lrf_tcp_port: int = 0) -> dict:
    """Start the rig, print the endpoints as one JSON line, pace the world until stop is set."""
    scn = load_scenario(scenario)
    rig = HilRig(scn, run_dir, speed, lrf_tcp_port=lrf_tcp_port)
    try:
        endpoints = rig.start()
        line = {"scenario": scn.name, "speed": speed, **endpoints,
                "can_interface": "slcan", "can_bitrate": 1_000_000, "wheels": list(rig.wheels()),
                "plan": plan_table(scn)}
        print(json.dumps(line), flush=True)
        rig.loop.hold(lambda: rig.tilt.commands > 0 or stop.is_set(), timeout_wall_s=1e9)
        stats = rig.loop.run(stop.is_set, float("inf"), timeout_wall_s=1e9)
    finally:
        rig.close()
    return {"steps": stats.steps, "max_lag_s": stats.max_lag_s}


def cmd_devices(args: argparse.Namespace) -> int:
    """Body of the ``devices`` subcommand; returns the exit code."""
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with tempfile.TemporaryDirectory(prefix="rover-bench-devices-") as tmp:
            serve(args.scenario, args.speed, stop, Path(tmp), getattr(args, "lrf_port", 0))
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
