"""The campaign file (TOML), read strictly: every problem is named together, with its key, and nothing runs.

::

    [campaign]
    name = "slip_histories"          # required
    description = "..."
    scenario = "slip_ramp"           # base scenario: a library name or a path (relative to this file);
                                     # an array of them is an axis named "scenario"
    seeds = {first = 0, count = 24}  # or an array [0, 1, 2]; default: the base scenario's seed
    samples = 20                     # with [random]: parameter samples (each run at every seed)
    sample_seed = 0                  # seeds the random samples
    require_pass_rate = 0.95         # optional: exit 1 when fewer runs pass
    measure = "scenario"             # or "line_travel": the per-line travel error of Figure 15

    [set]                            # fixed for every run
    "scenario.duration_s" = 10.0
    "lrf.preset" = "ideal"           # the sigma swept below is the ideal preset's

    [grid]                           # axes of the grid: every combination runs
    "rover.speed_m_s" = [0.01, 0.02, 0.05]
    [grid."slip.profile"]            # a table gives the values names
    step = [[0.0, 0.0], [5.0, 0.6]]
    [grid.attitude]                  # a name that is no parameter: a linked axis, label -> settings
    none = {"attitude_error.mode" = "none"}
    pm1 = {"attitude_error.mode" = "uniform", "attitude_error.bound_deg" = 1.0}

    [random]                         # sampled (seeded): uniform, loguniform, integers (inclusive), choice
    "lrf.noise_mm" = {uniform = [1.0, 5.0]}

    [[criteria]]                     # optional: replaces the base scenario's criteria
    metric = "slip_rmse"
    op = "<="
    value = 0.05
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.sensors.lrf_model import DEFAULT_PRESET
from estimator.errors import ConfigError
from estimator.validation import (
    REQUIRED,
    BadValueError,
    Problem,
    Validated,
    check_integer,
    check_number,
    check_table,
    choice,
    custom,
    field_specs,
    format_problems,
    integer,
    loads_toml,
    show,
    text,
)
from scenarios.campaigns.execute import MEASURES
from scenarios.campaigns.params import (
    clashes,
    dotted_entries,
    known_parameters,
    label,
    parameter_settings,
    unknown_parameter,
)
from scenarios.registry import is_path

TABLES = ("campaign", "set", "grid", "random", "criteria")
"""Top-level tables of a campaign file."""
DISTRIBUTIONS = ("uniform", "loguniform", "integers", "choice")
"""How a [random] parameter is drawn."""
MAX_SEEDS = 100_000
MAX_RUNS = 100_000
"""Most runs a campaign may expand to (scenarios x grid x samples x seeds): every run is built and checked
when the file is read, so a few lines asking for 10**10 runs would take all memory and never end."""
NOISE, PRESET = "lrf.noise_mm", "lrf.preset"
"""The ideal LRF preset's sigma and the preset: a sweep of the one needs the other to be ideal."""


def _scenario_names(value: Any) -> str | tuple[str, ...]:
    """A scenario name or path, or an array of distinct ones (an axis named "scenario")."""
    if isinstance(value, str) and value.strip():
        return value
    if isinstance(value, list | tuple) and value and all(isinstance(v, str) and v.strip() for v in value):
        if len(set(value)) != len(value):
            raise BadValueError(f"{show(value)}: scenarios repeat; allowed: distinct scenario names or paths")
        return tuple(value)
    raise BadValueError(f"{show(value)} is not allowed; allowed: a scenario name or path, or a non-empty "
                        "array of them")


def _seed_list(value: Any) -> tuple[int, ...] | None:
    """The seeds: an array of distinct integers >= 0, or {first = N, count = M}; None: the base's seed."""
    if value is None:
        return None
    if isinstance(value, Mapping) and set(value) == {"first", "count"}:
        first, count = check_integer(value["first"], 0), check_integer(value["count"], 1, MAX_SEEDS)
        return tuple(range(first, first + count))
    if isinstance(value, list | tuple) and value:
        seeds = tuple(check_integer(v, 0) for v in value)
        if len(set(seeds)) != len(seeds):
            raise BadValueError(f"{show(value)}: seeds repeat; allowed: distinct integers >= 0")
        return seeds
    raise BadValueError(f"{show(value)} is not allowed; allowed: an array of integers or "
                        "{first = N, count = M}")


def _pass_rate(value: Any) -> float | None:
    """None (no requirement) or a fraction of the runs in 0..1."""
    return None if value is None else check_number(value, 0.0, 1.0)


@dataclass(frozen=True)
class CampaignTable(Validated):
    """The [campaign] table: name, base scenario(s), seeds, random sampling, required pass rate, measure."""

    name: str = text(REQUIRED, nonempty=True, doc="the campaign's name (its output folder)")
    scenario: str | tuple[str, ...] = custom(REQUIRED, _scenario_names, schema={
        "anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}, "minItems": 1,
                                       "uniqueItems": True}]},
        doc="base scenario: a library name or a path relative to the campaign file; an array is an axis")
    description: str = text("")
    seeds: tuple[int, ...] | None = custom(None, _seed_list, schema={
        "anyOf": [{"type": "array", "items": {"type": "integer", "minimum": 0}, "minItems": 1},
                  {"type": "object", "properties": {"first": {"type": "integer", "minimum": 0},
                                                    "count": {"type": "integer", "minimum": 1}},
                   "required": ["first", "count"], "additionalProperties": False}]},
        doc="seeds of every run (default: the base scenario's seed)")
    samples: int | None = integer(None, 1, MAX_SEEDS, optional=True,
                                  doc="parameter samples drawn from [random] (each run at every seed)")
    sample_seed: int = integer(0, 0, doc="seeds the random samples")
    require_pass_rate: float | None = custom(None, _pass_rate, schema={"type": "number", "minimum": 0,
                                                                       "maximum": 1},
                                             doc="exit 1 when fewer runs pass")
    measure: str = choice("scenario", MEASURES, doc="what each run measures")


CAMPAIGN_KEYS = tuple(field_specs(CampaignTable))
"""Keys of the [campaign] table."""


class CampaignFileError(ConfigError):
    """A campaign file was refused; ``problems`` lists every (key path, message) found."""

    def __init__(self, source: str, problems: list[Problem]) -> None:
        super().__init__(format_problems(source, problems))
        self.problems = problems


@dataclass(frozen=True)
class Axis:
    """One grid axis: a name, and per value its label and the parameters it sets."""

    name: str
    labels: tuple[Any, ...]
    settings: tuple[dict[str, Any], ...]


@dataclass(frozen=True)
class Draw:
    """One [random] parameter: its distribution and the distribution's arguments."""

    name: str
    kind: str
    args: tuple[Any, ...]


@dataclass(frozen=True)
class Campaign:
    """A parsed campaign: the base scenarios' TOML data, fixed settings, grid axes, random draws, seeds."""

    name: str
    source: str
    scenario: str | tuple[str, ...]
    bases: dict[str, dict[str, Any]]
    seeds: tuple[int, ...]
    description: str = ""
    fixed: dict[str, Any] = field(default_factory=dict)
    axes: tuple[Axis, ...] = ()
    draws: tuple[Draw, ...] = ()
    samples: int = 1
    sample_seed: int = 0
    require_pass_rate: float | None = None
    measure: str = "scenario"


def load_campaign(path: str | Path) -> Campaign:
    """Read and check a campaign file; CampaignFileError (a ConfigError) names every problem."""
    from scenarios.campaigns.plan import check_runs

    source = str(path)
    try:
        data = loads_toml(Path(path).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: TOML syntax error: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{source}: cannot read campaign file: {exc}") from None
    campaign, problems = parse_campaign(data, source, Path(path).parent)
    if campaign is not None and (runs := run_count(campaign)) > MAX_RUNS:
        problems.append(("campaign", f"{runs} runs (scenarios x grid x samples x seeds): allowed at most "
                                     f"{MAX_RUNS}"))
    elif campaign is not None:
        problems += check_runs(campaign)
    if problems or campaign is None:
        raise CampaignFileError(source, problems)
    return campaign


def run_count(campaign: Campaign) -> int:
    """The runs a campaign expands to, counted without expanding it."""
    grid = math.prod(len(axis.labels) for axis in campaign.axes)
    samples = campaign.samples if campaign.draws else 1
    return len(campaign.bases) * grid * samples * max(len(campaign.seeds), 1)


def parse_campaign(data: Mapping[str, Any], source: str, here: Path) -> tuple[Campaign | None, list[Problem]]:
    """The campaign of a parsed TOML document and every problem found in it."""
    problems = [(k, f"unknown table; valid tables: {', '.join(TABLES)}") for k in data if k not in TABLES]
    head = data.get("campaign")
    if not isinstance(head, Mapping):
        return None, [*problems, ("campaign", f"missing table [campaign] (keys: {', '.join(CAMPAIGN_KEYS)})")]
    table, found = check_table(CampaignTable, head, "campaign")
    problems += found
    scenario = table.get("scenario", ())
    scenarios = (scenario,) if isinstance(scenario, str) else scenario
    bases = {s: _base(s, here, problems) for s in scenarios}
    if not bases or None in bases.values():
        return None, problems
    known = sorted({p for base in bases.values() for p in known_parameters(base)})
    kwargs = {"fixed": _fixed(data.get("set", {}), known, problems),
              "axes": _axes(data.get("grid", {}), known, problems),
              "draws": _draws(data.get("random", {}), known, problems),
              "seeds": _seeds(head, table, next(iter(bases.values())))}
    problems += _sampling(head, bool(kwargs["draws"]))
    problems += clashes(_owners(kwargs["fixed"], kwargs["axes"], kwargs["draws"]))
    problems += _unused_noise(bases, kwargs["fixed"], kwargs["axes"], kwargs["draws"])
    if "criteria" in data:
        bases = {s: {**base, "criteria": data["criteria"]} for s, base in bases.items()}
    chosen = {k: table[k] for k in ("sample_seed", "require_pass_rate", "measure") if k in table}
    camp = Campaign(name=table.get("name", ""), source=source, scenario=scenario, bases=bases,
                    description=table.get("description", ""), samples=table.get("samples") or 1,
                    **chosen, **kwargs)
    return camp, problems


def _base(scenario: str, here: Path, problems: list[Problem]) -> dict[str, Any] | None:
    """The base scenario's TOML data, its ``extends`` resolved (a library name, or a path relative to the
    campaign file)."""
    from scenarios.format.loader import parse_scenario, read_scenario

    target: str | Path = scenario
    if is_path(scenario) and not Path(scenario).is_absolute():
        target = here / scenario
    try:
        base, source = read_scenario(target)
        parse_scenario(base, source, mode="direct")
    except (ConfigError, OSError) as exc:
        problems.append(("campaign.scenario", f"{show(scenario)}: {exc}"))
        return None
    return base


def _unused_noise(bases: Mapping[str, Mapping[str, Any]], fixed: dict[str, Any], axes: tuple[Axis, ...],
                  draws: tuple[Draw, ...]) -> list[Problem]:
    """A sweep of ``lrf.noise_mm`` where every run's LRF is the datasheet one, which does not read it."""
    varied = [f"grid.{a.name}" for a in axes if any(NOISE in s for s in a.settings)]
    varied += [f"random.{d.name}" for d in draws if d.name == NOISE]
    presets = {fixed[PRESET]} if PRESET in fixed else {
        *(s[PRESET] for a in axes for s in a.settings if PRESET in s),
        *(b.get("lrf", {}).get("preset", DEFAULT_PRESET) for b in bases.values())}
    if not varied or "ideal" in presets:
        return []
    return [(where, f"{NOISE} is the ideal LRF preset's sigma, and every run's LRF is the datasheet one "
                    f"(the default), which does not read it: set \"{PRESET}\" = \"ideal\" in [set], or vary "
                    "the datasheet's own parameters (lrf.params)") for where in varied]


def _table(value: Any, where: str, problems: list[Problem]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        problems.append((where, f"expected a table, got {show(value)}"))
        return {}
    return value


def _owners(fixed: dict[str, Any], axes: tuple[Axis, ...],
            draws: tuple[Draw, ...]) -> list[tuple[str, set[str]]]:
    """Each campaign entry with the parameters it sets."""
    return ([(f"set.{name}", {name}) for name in fixed]
            + [(f"grid.{a.name}", set().union(*a.settings)) for a in axes]
            + [(f"random.{d.name}", {d.name}) for d in draws])


def _fixed(value: Any, known: list[str], problems: list[Problem]) -> dict[str, Any]:
    return parameter_settings(dotted_entries(_table(value, "set", problems), known), known, "set", problems)


def _axes(value: Any, known: list[str], problems: list[Problem]) -> tuple[Axis, ...]:
    axes = []
    for name, item in dotted_entries(_table(value, "grid", problems), known):
        where = f"grid.{name}"
        if name in known:
            axes.append(_parameter_axis(name, item, where, problems))
        elif isinstance(item, Mapping) and item and all(isinstance(v, Mapping) for v in item.values()):
            axes.append(_linked_axis(name, item, known, where, problems))
        else:
            problems.append((where, unknown_parameter(name, known)
                             + " (or a linked axis: a table of label = {parameter = value, ...})"))
    return tuple(axes)


def _parameter_axis(name: str, item: Any, where: str, problems: list[Problem]) -> Axis:
    if isinstance(item, Mapping) and item:
        labels, values = tuple(item), tuple(item.values())
    elif isinstance(item, list) and item:
        values = tuple(item)
        labels = tuple(label(v) for v in values)
    else:
        problems.append((where, "expected a non-empty array of values or a table of named values, "
                         f"got {show(item)}"))
        return Axis(name, (), ())
    if len(set(map(str, labels))) != len(labels):
        problems.append((where, f"values repeat: {show(list(labels))}; every grid value must differ"))
    return Axis(name, labels, tuple({name: v} for v in values))


def _linked_axis(name: str, item: Mapping, known: list[str], where: str, problems: list[Problem]) -> Axis:
    settings = {lab: parameter_settings(dotted_entries(values, known), known, f"{where}.{lab}", problems)
                for lab, values in item.items()}
    return Axis(name, tuple(settings), tuple(settings.values()))


def _draws(value: Any, known: list[str], problems: list[Problem]) -> tuple[Draw, ...]:
    draws = []
    for name, item in dotted_entries(_table(value, "random", problems), known):
        where = f"random.{name}"
        if (why := unknown_parameter(name, known)) is not None:
            problems.append((where, why))
            continue
        if not isinstance(item, Mapping) or len(item) != 1 or next(iter(item)) not in DISTRIBUTIONS:
            problems.append((where, f"{show(item)}: expected one of "
                             + ", ".join(f"{{{d} = [...]}}" for d in DISTRIBUTIONS)))
            continue
        kind, args = next(iter(item.items()))
        try:
            draws.append(Draw(name, kind, _draw_args(kind, args)))
        except BadValueError as exc:
            problems.append((f"{where}.{kind}", str(exc)))
    return tuple(draws)


def _draw_args(kind: str, args: Any) -> tuple[Any, ...]:
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise BadValueError(f"expected a non-empty array of values, got {show(args)}")
        return tuple(args)
    if not isinstance(args, list) or len(args) != 2:
        raise BadValueError(f"expected an array [low, high], got {show(args)}")
    if kind == "integers":
        lo, hi = (check_integer(v) for v in args)
    else:
        lo, hi = (check_number(v, 0.0, lo_open=True) if kind == "loguniform" else check_number(v)
                  for v in args)
    if not lo < hi:
        raise BadValueError(f"{show(args)}: low must be below high")
    return (lo, hi)


def _seeds(head: Mapping, table: Mapping[str, Any], base: Mapping) -> tuple[int, ...]:
    """The seeds of the table; without the key, the base scenario's seed; () when the key was refused."""
    if "seeds" in head:
        return table.get("seeds") or ()
    seed = base.get("scenario", {}).get("seed", 0)
    return (seed,) if isinstance(seed, int) else (0,)


def _sampling(head: Mapping, has_draws: bool) -> list[Problem]:
    """Random samples are counted when, and only when, there is a [random] table."""
    if has_draws and "samples" not in head:
        return [("campaign.samples", "missing: [random] needs the number of samples")]
    if not has_draws and "samples" in head:
        return [("campaign.samples", "samples needs a [random] table to draw from")]
    return []
