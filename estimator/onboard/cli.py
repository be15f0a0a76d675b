"""``rover-onboard --config FILE`` (or ``--replay FILE``): arguments, signals, devices, exit codes.

Loads the config, checks the output folder, opens the devices (devices.py), installs the SIGTERM /
SIGINT handlers that stop the main loop (app.py) and returns the exit code (exits.py).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from estimator.onboard.app import OnboardApp
from estimator.onboard.config import load_config
from estimator.onboard.devices import open_devices
from estimator.onboard.exits import EXIT_DEVICE, EXIT_OK, check_output_dir, run_guarded
from estimator.onboard.watchdog import device_watches


def build_parser() -> argparse.ArgumentParser:
    """Command-line arguments of rover-onboard."""
    parser = argparse.ArgumentParser(prog="rover-onboard", description="Onboard terrain recognition.")
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="onboard TOML file (required unless --replay)")
    parser.add_argument("--replay", type=Path, metavar="FILE",
                        help="re-run the estimator on a recording's raw device traffic (recording.mcap)")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="results of a --replay (default: FILE's folder/replay)")
    parser.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    return parser


def _install_signals(stop: threading.Event) -> None:
    def handler(signum: int, frame: object) -> None:
        stop.set()
    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the rover-onboard console script; returns the exit code (estimator/onboard/exits.py)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level, format="%(name)s %(levelname)s %(message)s")
    if args.replay is not None:
        from estimator.onboard.replay import replay_main

        return replay_main(args.replay, args.out, args.config)
    if args.config is None:
        parser.error("--config FILE is required (or --replay FILE)")
    stop = threading.Event()
    _install_signals(stop)
    return run_guarded(lambda: _run(args.config, stop), debug=args.log_level == "DEBUG")


def _run(config_path: Path, stop: threading.Event) -> int:
    """Load the config, check the output folder, open the devices, run the plan; the exit code."""
    cfg = load_config(config_path)
    if cfg.telemetry.enabled:
        from estimator.onboard.ground.link import load_key

        load_key(cfg.telemetry)  # a bad key file is a config error, before any device opens
    check_output_dir(cfg.output_dir)
    devices = open_devices(cfg)
    try:
        app = OnboardApp(cfg, devices.lrf, devices.can, stop)
        app.watches = device_watches(cfg, f"{cfg.can.interface}:{cfg.can.channel}")
        summary = app.run()
    finally:
        devices.close()
    print(f"rover-onboard: done ({summary['stopped_by']}), lines {summary['lines_processed']}, "
          f"lost {summary['lines_lost']}", file=sys.stderr)
    if summary["stopped_by"] == "device":
        print(f"rover-onboard: error: {summary['device_failure']}", file=sys.stderr)
        return EXIT_DEVICE
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
