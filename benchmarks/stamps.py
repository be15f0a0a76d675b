"""rover-onboard or rover-bench with the onboard's wall-clock stamps, for the latency benchmarks only.

The onboard program keeps data time only (the devices' time). The latency benchmarks also need the
host's monotonic clock at two points of the onboard process, which this wrapper notes around the
onboard app's stages without the app knowing:

- when the LRF driver hands the app its decoded lines: OUT/receive_times.npz, ``times`` rows
  (line device time s, monotonic s), read by devices/bench_hil_latency.py;
- when an alarm event or estimator state packet is handed to the downlink: OUT/telemetry_times.npz,
  ``apid``, ``t_us`` (device time) and ``monotonic_s``, read by gse/bench_telemetry.py.

OUT is the onboard's output folder. Run as ``python benchmarks/stamps.py onboard --config FILE``
(rover-onboard; what a HIL run starts with ``onboard_command=STAMPED_ONBOARD``) or
``python benchmarks/stamps.py bench ARGS`` (rover-bench ARGS: an in-process onboard app is stamped,
and a HIL run's onboard process is started through this wrapper).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

STAMPED_KINDS = ("alarm_event", "estimator_state")
"""The telemetry kinds whose hand-over time the telemetry benchmark measures."""


STAMPED_ONBOARD = (sys.executable, str(Path(__file__).resolve()), "onboard")
"""rover-onboard through this wrapper (``--config FILE`` follows)."""


class StampedLrf:
    """An LRF device whose polls note the monotonic time at which each line reached the app."""

    def __init__(self, lrf: Any, times: list[tuple[float, float]]) -> None:
        self._lrf = lrf
        self._times = times

    def poll(self) -> Any:
        """The wrapped driver's lines, each noted with the monotonic time now."""
        lines = self._lrf.poll()
        if lines:
            now = time.monotonic()
            self._times.extend((line.t_s, now) for line in lines)
        return lines

    def __getattr__(self, name: str) -> Any:
        return getattr(self._lrf, name)


def install_onboard() -> None:
    """Wrap the onboard app's LRF, its downlink's sends and its finish (for every app of this process)."""
    from estimator.onboard.app import OnboardApp
    from estimator.onboard.ground.link import Downlink
    from estimator.protocols.telemetry import PACKETS

    app_init, app_finish, send = OnboardApp.__init__, OnboardApp.finish, Downlink.send
    received: list[tuple[float, float]] = []
    handed: list[tuple[int, int, float]] = []

    def init(self: Any, cfg: Any, lrf: Any, *args: Any, **kwargs: Any) -> None:
        app_init(self, cfg, StampedLrf(lrf, received), *args, **kwargs)

    def stamped_send(self: Any, name: str, t_s: float, values: Any) -> bytes:
        if name in STAMPED_KINDS:
            handed.append((PACKETS[name].apid, round(t_s * 1e6), time.monotonic()))
        return send(self, name, t_s, values)

    def finish(self: Any) -> dict[str, Any]:
        summary = app_finish(self)
        out = Path(self.cfg.output_dir)
        np.savez_compressed(out / "receive_times.npz", times=np.array(received, dtype=float).reshape(-1, 2))
        if self.ground is not None:
            rows = np.array(handed, dtype=float).reshape(-1, 3)
            np.savez_compressed(out / "telemetry_times.npz", apid=rows[:, 0].astype(np.int64),
                                t_us=rows[:, 1].astype(np.int64), monotonic_s=rows[:, 2])
        return summary

    OnboardApp.__init__ = init  # type: ignore[method-assign]
    OnboardApp.finish = finish  # type: ignore[method-assign]
    Downlink.send = stamped_send  # type: ignore[method-assign]


def install_runner() -> None:
    """Start every HIL run's onboard process through this wrapper."""
    from bench.hil.onboard_process import OnboardProcess

    process_init = OnboardProcess.__init__

    def init(self: Any, config_path: Path, log_path: Path, command: Sequence[str] = STAMPED_ONBOARD) -> None:
        process_init(self, config_path, log_path, STAMPED_ONBOARD)

    OnboardProcess.__init__ = init  # type: ignore[method-assign]


def main(argv: Sequence[str]) -> int:
    """``onboard ARGS``: rover-onboard ARGS; ``bench ARGS``: rover-bench ARGS; both stamped."""
    if not argv or argv[0] not in ("onboard", "bench"):
        print("usage: stamps.py {onboard,bench} ARGS...", file=sys.stderr)
        return 2
    install_onboard()
    if argv[0] == "onboard":
        from estimator.onboard.cli import main as tool
    else:
        install_runner()
        from scenarios.cli.main import main as tool
    return tool(list(argv[1:]))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
