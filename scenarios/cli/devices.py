"""``rover-bench devices``: the world and its devices on ports, one JSON line of endpoints, served
until SIGINT/SIGTERM, then stopped cleanly (for an onboard program or a real driver started by hand).

Live from power-on, as real devices are: the simulated clock starts at once, paced to the wall; the
LRF spins and answers GD/MD/ME; the AMU streams after its start command; the rover stands and the
tilt holds until they are commanded.
"""

from __future__ import annotations

import argparse
import json
import signal
import tempfile
import threading
from pathlib import Path

from bench.hil.onboard_config import TEXT_BAUD
from scenarios.format.loader import load_scenario
from scenarios.runners.hil import HilRig
from scenarios.runners.onboard_plan import plan_table

TRUTH_RECORDS = 100
"""The truth the devices command keeps per channel (nobody judges it; memory stays flat)."""


def serve(scenario: str, speed: float, stop: threading.Event, run_dir: Path, lrf_tcp_port: int = 0) -> dict:
    """Start the rig, print the endpoints as one JSON line, pace the world until stop is set."""
    scn = load_scenario(scenario)
    rig = HilRig(scn, run_dir, speed, lrf_tcp_port=lrf_tcp_port, record_lines=False,
                 truth_records=TRUTH_RECORDS)
    try:
        endpoints = rig.start()
        line = {"scenario": scn.name, "speed": speed, **endpoints,
                "can_interface": "slcan", "can_bitrate": 1_000_000, "amu_baud": TEXT_BAUD,
                "wheels": list(rig.wheels()),
                "plan": plan_table(scn)}
        print(json.dumps(line), flush=True)
        stats = rig.loop.run(stop.is_set, timeout_wall_s=float("inf"))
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
