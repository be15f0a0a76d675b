"""HIL orchestration: the world stepped paced to wall time, the emulators ticked with simulated time,
and the onboard program as its own process with a generated config pointing at the ports.

The wall clock and sleep are injected (the scenario layer passes time.monotonic and time.sleep).
The world holds at t = 0 (devices ticked, nothing stepped) until the onboard has commanded the
tilt motor, so the scenario's timeline starts when the onboard is up, whatever its start-up time.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.hil.backends import BenchLrf
from estimator.errors import ConfigError, DeviceTimeout

WallClock = Callable[[], float]


@dataclass(frozen=True)
class PaceConfig:
    """Speed factor (simulated s per wall s), loop idle period and the most steps per pass."""

    speed: float = 1.0
    idle_s: float = 0.001
    max_steps_per_pass: int = 24

    def __post_init__(self) -> None:
        if not (isinstance(self.speed, int | float) and 0 < self.speed <= 1000):
            raise ConfigError(f"PaceConfig.speed={self.speed!r}: allowed 0 < speed <= 1000")
        if not 0 < self.idle_s <= 0.1:
            raise ConfigError(f"PaceConfig.idle_s={self.idle_s!r}: allowed 0 < idle_s <= 0.1")
        if not isinstance(self.max_steps_per_pass, int) or self.max_steps_per_pass < 1:
            raise ConfigError(f"PaceConfig.max_steps_per_pass={self.max_steps_per_pass!r}: an int >= 1")


@dataclass
class PaceStats:
    """What the paced loop measured: steps, worst lag behind the wall, line emission wall times."""

    steps: int = 0
    max_lag_s: float = 0.0
    line_wall_s: dict[float, float] = field(default_factory=dict)


class PacedLoop:
    """Steps the world under ``lock`` at ``speed`` times wall time and ticks the devices after each step."""

    def __init__(self, world: Any, lrf: BenchLrf, devices: Any, lock: threading.RLock, wall: WallClock,
                 sleep: Callable[[float], None], config: PaceConfig | None = None) -> None:
        self.world, self.lrf, self.devices, self.lock = world, lrf, devices, lock
        self.wall, self.sleep = wall, sleep
        self.config = config or PaceConfig()
        self.stats = PaceStats()

    def hold(self, ready: Callable[[], bool], timeout_wall_s: float) -> None:
        """Tick the devices at the current time, without stepping, until ready(); DeviceTimeout after."""
        deadline = self.wall() + timeout_wall_s
        while not ready():
            if self.wall() > deadline:
                raise DeviceTimeout(f"the onboard program did not command the devices "
                                    f"within {timeout_wall_s} s")
            self.devices.tick(self.world.clock.t_s)
            self.sleep(0.005)

    def step_once(self) -> None:
        """One physics step, its samples routed, then the devices ticked."""
        with self.lock:
            self.world.step()
            samples = self.world.drain()
        t_wall = self.wall()
        rest = self.lrf.take(samples)
        if len(rest) != len(samples):
            for s in samples:
                if hasattr(s, "ranges_mm"):
                    self.stats.line_wall_s[round(s.t_s, 6)] = t_wall
        self.devices.tick(self.world.clock.t_s)
        self.stats.steps += 1

    def run(self, done: Callable[[], bool], until_sim_s: float, timeout_wall_s: float) -> PaceStats:
        """Step paced until done() or until_sim_s; DeviceTimeout past timeout_wall_s of wall time."""
        wall0, sim0 = self.wall(), self.world.clock.t_s
        deadline = wall0 + timeout_wall_s
        dt = self.world.dt_s
        while not done() and self.world.clock.t_s < until_sim_s - 0.5 * dt:
            now = self.wall()
            if now > deadline:
                raise DeviceTimeout(f"HIL run exceeded {timeout_wall_s} s of wall time")
            target = min(sim0 + (now - wall0) * self.config.speed, until_sim_s)
            self.stats.max_lag_s = max(self.stats.max_lag_s, target - self.world.clock.t_s)
            steps = 0
            while self.world.clock.t_s < target - 0.5 * dt and steps < self.config.max_steps_per_pass:
                self.step_once()
                steps += 1
            if steps == 0:
                self.devices.tick(self.world.clock.t_s)
                self.sleep(self.config.idle_s)
        return self.stats


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ConfigError(f"cannot write {value!r} to TOML")


def to_toml(tables: Mapping[str, Mapping[str, Any]]) -> str:
    """A TOML document of flat tables (the onboard config the bench generates)."""
    lines = []
    for name, table in tables.items():
        lines.append(f"[{name}]")
        lines += [f"{key} = {_toml_value(value)}" for key, value in table.items()]
        lines.append("")
    return "\n".join(lines)


def onboard_tables(endpoints: Mapping[str, str], out_dir: Path, *, wheels: tuple[str, ...],
                   plan: Mapping[str, Any], estimator: Mapping[str, Any], lrf: str = "lrf_tcp",
                   extra: Mapping[str, Mapping[str, Any]] | None = None) -> dict:
    """The onboard config's tables for the bench's ports (LRF on TCP or pty, CAN on the SLCAN pty).

    ``extra``: further tables as they are (the onboard's [slip] and [alarm]).
    """
    return {
        "lrf": {"url": endpoints[lrf], "timeout_s": 0.5},
        "can": {"interface": "slcan", "channel": endpoints["can_pty"], "bitrate": 1_000_000,
                "wheels": list(wheels)},
        "plan": dict(plan),
        "estimator": dict(estimator),
        "output": {"dir": str(out_dir)},
        "onboard": {"record_receive_times": True},
        **{name: dict(table) for name, table in (extra or {}).items()},
    }


class OnboardProcess:
    """``rover-onboard`` as a subprocess (sys.executable -m); stopped by its own pid."""

    def __init__(self, config_path: Path, log_path: Path) -> None:
        self.config_path = Path(config_path)
        self.log_path = Path(log_path)
        self.proc: subprocess.Popen | None = None
        self._log = None

    def start(self) -> OnboardProcess:
        """Launch the onboard program."""
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in stop()
        cmd = [sys.executable, "-m", "estimator.onboard.app", "--config", str(self.config_path)]
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT)
        return self

    @property
    def returncode(self) -> int | None:
        """Exit code, or None while it runs."""
        return None if self.proc is None else self.proc.poll()

    def running(self) -> bool:
        """True while the process runs."""
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """SIGTERM to its pid, wait, SIGKILL to its pid if it will not stop; returns its exit code."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout_s)
        if self._log is not None:
            self._log.close()
            self._log = None
        return self.returncode

    def log_text(self) -> str:
        """What the process printed so far."""
        return self.log_path.read_text(encoding="utf-8", errors="replace") if self.log_path.exists() else ""
