"""What made a result: the project's version and commit, the resolved scenario and its hash, the seeds,
Python and the key libraries, the host's cores and load when the run started, and the run's durations."""

from __future__ import annotations

import configparser
import hashlib
import os
import platform
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from scenarios.format.schema import Scenario
from scenarios.suite.toml_text import scenario_toml

PROJECT = "rover-bench"
LIBRARIES = ("numpy", "scipy", "pybullet", "python-can", "pyserial", "cantools", "tqdm")
"""Distributions whose versions every result records."""
_ROOT = Path(__file__).resolve().parents[2]


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(_ROOT), *args], capture_output=True, text=True, timeout=20,
                              check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


@cache
def source_version() -> dict[str, Any]:
    """The project's version, its git commit and whether tracked files differ from it ("unknown" outside
    the project's own git work tree, e.g. an installed wheel)."""
    version = _version(PROJECT)
    top = _git("rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != _ROOT:
        return {"version": version, "commit": "unknown", "tree": "unknown"}
    version = _tree_version() or version  # an editable install's metadata keeps the version it was made at
    commit = _git("rev-parse", "HEAD") or "unknown"
    status = _git("status", "--porcelain", "--untracked-files=no")
    tree = "unknown" if status is None else ("dirty" if status else "clean")
    return {"version": version, "commit": commit, "tree": tree}


def _tree_version() -> str | None:
    """The version the source tree's setup.cfg declares."""
    parser = configparser.ConfigParser()
    try:
        parser.read(_ROOT / "setup.cfg", encoding="utf-8")
    except configparser.Error:
        return None
    return parser.get("metadata", "version", fallback=None)


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def software() -> dict[str, Any]:
    """Python and the key libraries' versions."""
    return {"python": platform.python_version(), "implementation": platform.python_implementation(),
            "executable": sys.executable, "platform": platform.platform(),
            "libraries": {name: _version(name) for name in LIBRARIES}}


@dataclass(frozen=True)
class Start:
    """The moment a run started: UTC time, a monotonic clock, and the host's cores and load."""

    utc: str = field(default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))
    monotonic: float = field(default_factory=time.monotonic)
    cpu_count: int | None = field(default_factory=os.cpu_count)
    loadavg: tuple[float, float, float] | None = field(default_factory=lambda: _loadavg())

    def host(self) -> dict[str, Any]:
        """The host as the run found it."""
        return {"cpu_count": self.cpu_count, "loadavg_1_5_15": self.loadavg, "started_utc": self.utc}


def _loadavg() -> tuple[float, float, float] | None:
    try:
        return os.getloadavg()
    except OSError:
        return None


def scenario_record(scenario: Scenario, overrides: Sequence[tuple[str, Any]] = ()) -> dict[str, Any]:
    """The resolved scenario as TOML text with its sha256, where it came from and what was set over it."""
    text = scenario_toml(scenario)
    return {"source": scenario.source, "overrides": {k: v for k, v in overrides},
            "toml": text, "sha256": hashlib.sha256(text.encode()).hexdigest()}


def provenance(scenario: Scenario, start: Start, *, overrides: Sequence[tuple[str, Any]] = (),
               metrics: Mapping[str, Any] | None = None, sim_s: float | None = None) -> dict[str, Any]:
    """The ``provenance`` record of one run's result.json."""
    measured = (metrics or {}).get("sim_s")
    simulated = measured if isinstance(measured, int | float) else sim_s
    return {
        "project": source_version(),
        "scenario": scenario_record(scenario, overrides),
        "seed": scenario.seed,
        "seeds": scenario.seeds(),
        "software": software(),
        "host": start.host(),
        "durations": {"wall_s": time.monotonic() - start.monotonic, "simulated_s": simulated,
                      "scenario_duration_s": scenario.duration_s},
    }
