"""The runs of a suite or of several scenarios, each loaded and checked before any of them starts."""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from scenarios.format.schema import Scenario
from scenarios.registry import get_runner
from scenarios.suite.overrides import Override, load
from scenarios.suite.spec import RunEntry

DIRECT_PACE = 3.0
"""Simulated seconds per wall second a direct run makes here (flat_standing: 30 s in about 10 s), for
ordering the runs only (the longest start first)."""


@dataclass(frozen=True)
class PlannedRun:
    """One run: its name (and folder), scenario argument, the seed and mode set over the file's, the
    overrides, and the scenario they resolve to (checked)."""

    name: str
    scenario_ref: str
    seed: int | None
    mode: str | None
    overrides: tuple[Override, ...]
    scenario: Scenario

    def cost_s(self, speed: float) -> float:
        """Rough wall time, to start the longest runs first."""
        pace = speed if self.scenario.mode == "hil" else DIRECT_PACE
        return self.scenario.duration_s / pace


def merge(first: Sequence[Override], later: Sequence[Override]) -> tuple[Override, ...]:
    """Overrides of ``first`` with those of ``later`` laid over (the command line over the suite file)."""
    out = dict(first)
    out.update(dict(later))
    return tuple(out.items())


def plan_runs(entries: Sequence[RunEntry], *, sets: Sequence[Override] = (), seed: int | None = None,
              mode: str | None = None) -> list[PlannedRun]:
    """Every run of the entries (one per seed), loaded and checked; one ConfigError naming every problem.

    ``sets``, ``seed`` and ``mode`` come from the command line and apply to every run over the file's.
    """
    runs: list[PlannedRun] = []
    errors: list[str] = []
    for i, entry in enumerate(entries):
        seeds: Sequence[int | None] = (seed,) if seed is not None else (entry.seeds or (None,))
        overrides = merge(entry.set, sets)
        origin = {k: f"runs[{i}].set" for k, _ in entry.set} | {k: "--set" for k, _ in sets}
        for one in seeds:
            try:
                runs.append(_planned(entry, one, mode or entry.mode, overrides, origin, len(seeds) > 1))
            except ConfigError as exc:
                errors.append(f"run {i + 1} ({entry.scenario}{_seed_text(one)}): {exc}")
    errors += _duplicate_names(runs, entries)
    if errors:
        raise ConfigError("\n".join(errors))
    return _unique(runs)


def _seed_text(seed: int | None) -> str:
    return "" if seed is None else f", seed {seed}"


def _planned(entry: RunEntry, seed: int | None, mode: str | None, overrides: tuple[Override, ...],
             origin: dict[str, str], several: bool) -> PlannedRun:
    scenario = load(entry.scenario, overrides, seed=seed, mode=mode, origin=origin)
    with contextlib.suppress(ImportError):  # a runner that cannot be imported: the run's error (exit 3)
        get_runner(scenario.mode)  # an unknown mode is bad input
    name = entry.name or folder_name(scenario.name)
    if several:
        name = f"{name}-seed{scenario.seed}"
    return PlannedRun(name, entry.scenario, seed, mode, overrides, scenario)


def folder_name(text: str) -> str:
    """A name usable as a folder: characters other than letters, digits, '_', '-', '.' become '_'."""
    out = "".join(c if c.isalnum() or c in "_-." else "_" for c in text).strip(".")
    return out or "run"


def _duplicate_names(runs: Sequence[PlannedRun], entries: Sequence[RunEntry]) -> list[str]:
    explicit = [e.name for e in entries if e.name]
    return [f"runs: the name {n!r} is given to several runs; each run needs its own folder"
            for n in sorted(set(explicit)) if explicit.count(n) > 1]


def _unique(runs: list[PlannedRun]) -> list[PlannedRun]:
    """Runs whose names repeat (one scenario twice) made distinct: ``name``, ``name-2``, ..."""
    seen: dict[str, int] = {}
    out = []
    for run in runs:
        count = seen.get(run.name, 0) + 1
        seen[run.name] = count
        if count > 1:
            run = PlannedRun(f"{run.name}-{count}", run.scenario_ref, run.seed, run.mode, run.overrides,
                             run.scenario)
        out.append(run)
    return out


def child_args(run: PlannedRun, out_dir: Path, options: dict[str, Any]) -> list[str]:
    """The ``rover-bench run`` arguments of one run: what a user would type to run it alone."""
    from scenarios.suite.toml_text import value

    args = ["run", run.scenario_ref, "--out", str(out_dir)]
    if run.seed is not None:
        args += ["--seed", str(run.seed)]
    if run.mode is not None:
        args += ["--mode", run.mode]
    for key, item in run.overrides:
        args += ["--set", f"{key}={value(item)}"]
    for option, item in options.items():
        if item is not None:
            args += [option, str(item)]
    return args
