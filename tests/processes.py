"""Console scripts as child processes, the way a user runs them: started with subprocess on real
ports, and always stopped by their own pid (never by name), their pipes closed, so that the suite's
leak check (tests/conftest.py) finds nothing left behind."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path


def script(name: str) -> str:
    """The path of one of this environment's console scripts (rover-bench, rover-onboard, dask...)."""
    return str(Path(sys.executable).with_name(name))


def stop(proc: subprocess.Popen, how: signal.Signals = signal.SIGTERM, timeout_s: float = 15.0) -> None:
    """Stop proc if it still runs: send it `how`, wait timeout_s, then SIGKILL; close its pipes."""
    try:
        if proc.poll() is None:
            proc.send_signal(how)
        try:
            proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
    finally:
        for pipe in (proc.stdin, proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()


@contextmanager
def child(command: Sequence[str], how: signal.Signals = signal.SIGTERM, timeout_s: float = 15.0,
          **popen) -> Iterator[subprocess.Popen]:
    """A child process for the with-block; stopped on exit as `stop` does (by its own pid)."""
    proc = subprocess.Popen(list(command), **popen)
    try:
        yield proc
    finally:
        stop(proc, how, timeout_s)


@contextmanager
def devices(*args: str) -> Iterator[tuple[subprocess.Popen, dict]]:
    """``rover-bench devices ARGS`` as a child process, with the endpoints from its first line."""
    command = [script("rover-bench"), "devices", *args]
    with child(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        line = proc.stdout.readline()
        assert line, proc.stderr.read()
        yield proc, json.loads(line)


def wait_for_file(path: Path, timeout_s: float, proc: subprocess.Popen) -> None:
    """Wait until ``path`` exists; fail if ``proc`` ends first or the time runs out."""
    end = time.monotonic() + timeout_s
    while not path.exists():
        assert proc.poll() is None, f"{proc.args[0]} ended before {path} appeared"
        assert time.monotonic() < end, f"{path} never appeared"
        time.sleep(0.1)


def run_scenario_text(folder: Path, name: str, text: str, timeout_s: float) -> Path:
    """Write a scenario into ``folder``, run it with ``rover-bench run`` (to a pass or a fail); its output."""
    scenario = folder / f"{name}.toml"
    scenario.write_text(text, encoding="utf-8")
    out = folder / "run"
    done = subprocess.run([script("rover-bench"), "run", str(scenario), "--out", str(out)],
                          capture_output=True, text=True, timeout=timeout_s)
    assert done.returncode in (0, 1), done.stdout + done.stderr
    return out
