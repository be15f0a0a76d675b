"""A campaign's runs: every grid combination x random sample x seed, each keyed by a stable hash."""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimator.errors import ConfigError
from estimator.validation import Problem
from scenarios.campaigns.params import label, run_data, run_key
from scenarios.campaigns.spec import Campaign, Draw
from scenarios.format.loader import ScenarioFileError, parse_scenario

SCENARIO_AXIS = "scenario"
"""The axis of a campaign over several base scenarios."""


@dataclass(frozen=True)
class Run:
    """One run of a campaign: its place, key, seed, the label of each axis and its scenario data."""

    index: int
    key: str
    seed: int
    labels: dict[str, Any]
    settings: dict[str, Any]
    data: dict[str, Any]


def axis_names(campaign: Campaign) -> list[str]:
    """The columns that tell runs apart: the scenario (an array of them), the grid axes, the random
    parameters (then the seed)."""
    head = [] if isinstance(campaign.scenario, str) else [SCENARIO_AXIS]
    return head + [a.name for a in campaign.axes] + [d.name for d in campaign.draws]


def _sample(draw: Draw, rng: np.random.Generator) -> Any:
    lo_hi = draw.args
    if draw.kind == "uniform":
        return float(rng.uniform(*lo_hi))
    if draw.kind == "loguniform":
        return float(np.exp(rng.uniform(np.log(lo_hi[0]), np.log(lo_hi[1]))))
    if draw.kind == "integers":
        return int(rng.integers(lo_hi[0], lo_hi[1], endpoint=True))
    return draw.args[int(rng.integers(len(draw.args)))]


def samples(campaign: Campaign) -> list[dict[str, Any]]:
    """The random parameter samples (one empty sample without [random]); seeded by sample_seed."""
    if not campaign.draws:
        return [{}]
    rng = np.random.default_rng(campaign.sample_seed)
    return [{d.name: _sample(d, rng) for d in campaign.draws} for _ in range(campaign.samples)]


def expand(campaign: Campaign) -> list[Run]:
    """Every run of the campaign in a fixed order (grid, then sample, then seed)."""
    runs: list[Run] = []
    grid = itertools.product(*(range(len(a.labels)) for a in campaign.axes))
    for combo in itertools.product(campaign.bases, grid, samples(campaign), campaign.seeds):
        scenario, picks, drawn, seed = combo
        settings = dict(campaign.fixed)
        labels: dict[str, Any] = {} if isinstance(campaign.scenario, str) else {SCENARIO_AXIS: scenario}
        for axis, i in zip(campaign.axes, picks, strict=True):
            settings.update(axis.settings[i])
            labels[axis.name] = axis.labels[i]
        settings.update(drawn)
        labels.update({k: label(v) for k, v in drawn.items()})
        data = run_data(campaign.bases[scenario], settings, seed)
        key = run_key(data if campaign.measure == "scenario" else {"measure": campaign.measure, **data})
        runs.append(Run(len(runs), key, seed, labels, settings, data))
    return runs


def _same(value: Any, wanted: str) -> bool:
    """Whether a run's label is the value given on the command line (``0.020`` is the label ``0.02``)."""
    if str(value) == wanted:
        return True
    try:
        return not isinstance(value, bool) and float(value) == float(wanted)
    except (TypeError, ValueError):
        return False


def _values(runs: list[Run], name: str) -> list[str]:
    """The distinct values an axis (or the seed) takes over the runs, in their order."""
    seen = {str(r.seed if name == "seed" else r.labels[name]): None for r in runs}
    return list(seen)


def select(campaign: Campaign, runs: list[Run], only: dict[str, list[str]]) -> list[Run]:
    """The runs whose label (or seed) is one of the given values, per axis; ConfigError on an unknown axis
    or on a value no run has (naming the values there are)."""
    axes = ["seed", *axis_names(campaign)]
    for name in only:
        if name not in axes:
            raise ConfigError(f"--only {name}: not an axis of campaign {campaign.name!r}; "
                              f"axes: {', '.join(axes)}")

    def has(run: Run, name: str, wanted: list[str]) -> bool:
        value = run.seed if name == "seed" else run.labels[name]
        return any(_same(value, w) for w in wanted)
    for name, wanted in only.items():
        missing = [w for w in wanted if not any(has(r, name, [w]) for r in runs)]
        if missing:
            raise ConfigError(f"--only {name}={','.join(missing)}: no run of campaign {campaign.name!r} has "
                              f"this value; {name} takes: {', '.join(_values(runs, name))}")
    chosen = [r for r in runs if all(has(r, name, wanted) for name, wanted in only.items())]
    if not chosen:
        raise ConfigError(f"--only {only}: no run of campaign {campaign.name!r} has these values together")
    return chosen


def _origin(campaign: Campaign, run: Run, key: str) -> str:
    """The campaign entry that set a scenario key of a run (for an error message)."""
    for axis in campaign.axes:
        lab = run.labels[axis.name]
        for param in axis.settings[list(axis.labels).index(lab)]:
            if key == param or key.startswith(param + ".") or param.startswith(key + "."):
                return f"grid.{axis.name}" + ("" if param == axis.name else f".{lab}")
    for name in run.settings:
        if key == name or key.startswith(name + ".") or name.startswith(key + "."):
            source = "random" if name in {d.name for d in campaign.draws} else "set"
            return f"{source}.{name}"
    return "criteria" if key.startswith("criteria") else f"campaign.scenario ({key})"


def check_runs(campaign: Campaign) -> list[Problem]:
    """Build every run's scenario as the format would (nothing runs): the problems, each once (and at most
    SHOWN_PER_KEY of one campaign entry on one scenario key, as a [random] entry can fail every sample)."""
    problems: dict[tuple[str, str], tuple[str, str]] = {}
    if not campaign.seeds:  # the seeds were refused: check the parameters at one seed all the same
        campaign = dataclasses.replace(campaign, seeds=(0,))
    for run in expand(campaign):
        try:
            parse_scenario(run.data, campaign.source, mode="direct", measure=campaign.measure)
            found = []
        except ScenarioFileError as exc:
            found = exc.problems
        except ConfigError as exc:
            found = [("scenario", str(exc))]
        for key, msg in found:
            where = _origin(campaign, run, key)
            problems[(where, msg if where.endswith(key) else f"{key}: {msg}")] = (where, key)
    return _at_most(problems, SHOWN_PER_KEY)


SHOWN_PER_KEY = 3
"""Problems shown per campaign entry and scenario key."""


def _at_most(problems: dict[tuple[str, str], tuple[str, str]], shown: int) -> list[Problem]:
    """The first ``shown`` problems of each (entry, key), then how many more runs it refused."""
    count: dict[tuple[str, str], int] = {}
    out = []
    for problem, group in problems.items():
        count[group] = count.get(group, 0) + 1
        if count[group] <= shown:
            out.append(problem)
    return out + [(where, f"and {n - shown} more run(s) refused by this entry the same way")
                  for (where, _), n in count.items() if n > shown]
