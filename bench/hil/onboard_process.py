"""``rover-onboard`` as a subprocess of a HIL run: started, awaited until it exits by itself, stopped by pid.

The runner never kills a process that has finished its plan: the onboard prints ``PLAN_DONE_MARK`` on
its log when its plan has ended and it starts writing its results; from then on ``stop`` sends no
signal and only waits (bounded by ``WRITE_GRACE_S``, the time a result write may take).
"""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import IO

PLAN_DONE_MARK = "rover-onboard: plan done"
"""The line the onboard program logs when its plan has ended (its interface to a supervisor)."""
WRITE_GRACE_S = 300.0
"""How long a process that has finished its plan is given to write its results and exit."""
ONBOARD_COMMAND = (sys.executable, "-m", "estimator.onboard.cli")
"""rover-onboard; ``--config FILE`` follows."""


class OnboardProcess:
    """``rover-onboard`` as a subprocess (sys.executable -m); signalled only by its own pid.

    ``command``: what starts it, ``--config FILE`` appended (a benchmark's wrapper in its place).
    """

    def __init__(self, config_path: Path, log_path: Path, command: Sequence[str] = ONBOARD_COMMAND) -> None:
        self.config_path = Path(config_path)
        self.log_path = Path(log_path)
        self.command = tuple(command)
        self.proc: subprocess.Popen | None = None
        self._log: IO[bytes] | None = None
        self.signalled: str | None = None
        """'SIGTERM' or 'SIGKILL' when the runner had to stop it, else None."""

    def start(self) -> OnboardProcess:
        """Launch the onboard program, its output to the log file."""
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in close()
        cmd = [*self.command, "--config", str(self.config_path)]
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT)
        return self

    @property
    def returncode(self) -> int | None:
        """Exit code (negative: the signal that ended it), or None while it runs."""
        return None if self.proc is None else self.proc.poll()

    def running(self) -> bool:
        """True while the process runs."""
        return self.proc is not None and self.proc.poll() is None

    def plan_done(self) -> bool:
        """True once the onboard has logged the end of its plan."""
        return PLAN_DONE_MARK in self.log_text()

    def wait(self, timeout_s: float) -> int | None:
        """Wait up to timeout_s for it to exit by itself; its exit code, or None while it still runs."""
        if self.proc is None:
            return None
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """End it: only wait if it finished its plan, else SIGTERM (then SIGKILL) its pid; its exit code."""
        if self.proc is None or self.proc.poll() is not None:
            return self.returncode
        if self.plan_done() and self.wait(WRITE_GRACE_S) is not None:
            return self.returncode
        self.signalled = "SIGTERM"
        self.proc.send_signal(signal.SIGTERM)
        if self.wait(timeout_s) is None:
            self.signalled = "SIGKILL"
            self.proc.kill()
            self.proc.wait(timeout_s)
        return self.returncode

    def close(self) -> None:
        """Stop it if it still runs and close the log (idempotent)."""
        self.stop()
        if self._log is not None:
            self._log.close()
            self._log = None

    def log_text(self) -> str:
        """What the process printed so far."""
        return self.log_path.read_text(encoding="utf-8", errors="replace") if self.log_path.exists() else ""
