"""The scenario: frozen, validated dataclasses, one per TOML section (the one schema description).

A scenario file has a ``[scenario]`` table (name, description, duration_s, seed, mode) and optional
tables ``[terrain]``, ``[rover]``, ``[tilt]``, ``[slip]``, ``[attitude_error]``, ``[lrf]``,
``[disturbance]``, ``[estimator]`` and the arrays ``[[faults]]`` (scheduled faults,
firmware_sim.fault_plan), ``[[commands]]`` (scheduled ground commands, scenarios.format.commands; HIL
mode) and ``[[criteria]]``. Each field below declares its type,
range or choices and default once; ``scenarios.format.loader`` reads files against these declarations.

Seeds: every random part takes its seed from ``Scenario.seed_for(component)``, derived from the
scenario seed unless the file sets one explicitly (only ``terrain.seed`` can be set).
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from bench.sensors.lrf_model import DEFAULT_PRESET, LRF_PARAMS_SCHEMA, PRESETS
from bench.sensors.lrf_model import check_params as check_lrf_params
from bench.terrain.heightfield import check_terrain_params, terrain_kinds
from estimator.onboard.config import SWEEPING_PLANS, TILT_PLANS, EstimatorOptions, PlanConfig, SlipOptions
from estimator.validation import (
    BadValueError,
    Problem,
    Validated,
    choice,
    custom,
    flag,
    integer,
    number,
    same_as,
    section,
    sections,
    show,
    text,
)
from firmware_sim.fault_plan import FaultEvent
from scenarios.format.commands import ScheduledCommand, command_problems
from scenarios.format.criteria import Criterion
from scenarios.format.metrics import unavailable
from scenarios.format.values import (
    BIAS_SCHEMA,
    SLIP_PROFILE_SCHEMA,
    TABLE_SCHEMA,
    bias_vector,
    slip_profile,
    table,
)

MODES = ("hil", "direct")
"""How a scenario runs: through the real wire protocols (hil) or in-process (direct)."""
MAX_SEED = 2**63 - 1
SEEDED = ("terrain", "lrf", "attitude", "disturbance", "rover", "faults")
"""Random parts whose seeds derive from the scenario seed (``Scenario.seed_for``)."""


@dataclass(frozen=True)
class TerrainConfig(Validated):
    """Terrain generator by name, its seed (None: derived from the scenario seed) and its parameters."""

    kind: str = choice("flat", tuple(terrain_kinds()), doc="terrain generator (bench.terrain.kinds)")
    seed: int | None = integer(None, 0, MAX_SEED, optional=True, doc="default: from the scenario seed")
    params: Mapping[str, Any] = custom(MappingProxyType({}), table, schema=TABLE_SCHEMA,
                                       doc="the generator's parameters, declared by its kind")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The parameters are those the kind declares, each of its type and in its range."""
        return check_terrain_params(values["kind"], values["params"], "params")[1]


@dataclass(frozen=True)
class RoverConfig(Validated):
    """Rover build, commanded speed, and stands (the wheels stop) during the moving part."""

    build: str = choice("four_wheel", ("four_wheel", "three_wheel"))
    speed_m_s: float = number(0.02, 0.0, 0.05)
    stops: tuple[tuple[float, float], ...] = same_as(PlanConfig, "stops")


@dataclass(frozen=True)
class TiltConfig(Validated):
    """Standing reference scan and moving tilt plan (angles from the downward vertical)."""

    reference: str = choice("sweep", ("sweep", "none"), doc="standing full sweep 90->20 deg first")
    plan: str = choice("sweep", TILT_PLANS,
                       doc="sweep start->end, hold at start_deg, or nod start<->end for the whole drive")
    start_deg: float = number(90.0, 20.0, 90.0)
    end_deg: float = number(20.0, 20.0, 90.0)
    rate_deg_s: float = number(7.0, 0.0, 7.0, lo_open=True)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """A sweep or a nod needs distinct start and end angles."""
        plan = values.get("plan", "sweep")
        if plan in SWEEPING_PLANS and values.get("start_deg", 90.0) == values.get("end_deg", 20.0):
            return [("end_deg", f"{values.get('end_deg')!r}: a {plan} needs end_deg != start_deg "
                                "(use plan = 'hold' for a fixed angle)")]
        return []

    @property
    def sweep_s(self) -> float:
        """Duration of one pass start -> end (0 for hold; a nod repeats it back and forth)."""
        return 0.0 if self.plan == "hold" else abs(self.start_deg - self.end_deg) / self.rate_deg_s


@dataclass(frozen=True)
class SlipConfig(Validated):
    """Prescribed true slip ratio s(t), piecewise linear through [t_s, s] points (empty: no slip)."""

    profile: tuple[tuple[float, float], ...] = custom((), slip_profile, schema=SLIP_PROFILE_SCHEMA,
                                                      doc="[t_s, s] points, t_s increasing")

    def at(self, t_s: float | np.ndarray) -> float | np.ndarray:
        """Slip ratio at time t (held constant before the first and after the last point)."""
        if not self.profile:
            return np.zeros_like(t_s, dtype=float) if isinstance(t_s, np.ndarray) else 0.0
        ts, ss = zip(*self.profile, strict=True)
        out = np.interp(t_s, ts, ss)
        return out if isinstance(t_s, np.ndarray) else float(out)


@dataclass(frozen=True)
class AttitudeErrorConfig(Validated):
    """Error the attitude sensor adds: uniform in +-bound_deg or gaussian (noise_deg), plus a bias."""

    mode: str = choice("none", ("none", "uniform", "gaussian"))
    bound_deg: float = number(0.0, 0.0, 10.0, doc="uniform bound; gaussian is clipped at it if > 0")
    axes: str = choice("both", ("pitch", "roll", "both"))
    bias_deg: tuple[float, float, float] = custom((0.0, 0.0, 0.0), bias_vector, schema=BIAS_SCHEMA,
                                                  doc="[roll, pitch, yaw]")
    noise_deg: float = number(0.0, 0.0, 10.0, doc="gaussian sigma")
    per_line: bool = flag(True, doc="one draw per scan line (else per 50 Hz sample)")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """uniform needs bound_deg > 0; gaussian needs noise_deg > 0."""
        mode = values.get("mode", "none")
        if mode == "uniform" and values.get("bound_deg", 0.0) <= 0.0:
            return [("bound_deg", f"{values.get('bound_deg', 0.0)!r}: mode 'uniform' needs bound_deg > 0")]
        if mode == "gaussian" and values.get("noise_deg", 0.0) <= 0.0:
            return [("noise_deg", f"{values.get('noise_deg', 0.0)!r}: mode 'gaussian' needs noise_deg > 0")]
        return []


@dataclass(frozen=True)
class LrfConfig(Validated):
    """The laser range finder's error preset (with its parameters), range noise and maximum range."""

    preset: str = choice(DEFAULT_PRESET, PRESETS,
                         doc="datasheet (the default): the UTM-30LX-EW's errors "
                             "(bench/sensors/lrf_model.py); "
                             "ideal: Gaussian noise_mm, the same everywhere (the paper's Figure 15 set-up)")
    params: Mapping[str, Any] = custom(MappingProxyType({}), table, schema=LRF_PARAMS_SCHEMA,
                                       doc="overrides of the datasheet table's parameters")
    noise_mm: float = number(0.0, 0.0, 200.0, doc="the ideal preset's Gaussian sigma (datasheet: unused)")
    max_range_m: float = number(30.0, 0.0, 80.0, lo_open=True)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The parameters are the preset's, each of its type and in its range."""
        return check_lrf_params(values["preset"], values["params"])


@dataclass(frozen=True)
class DisturbanceConfig(Validated):
    """Scripted external force on the chassis (Experiment 2's hand): amplitude and period."""

    kind: str = choice("none", ("none", "hand"))
    amplitude_n: float = number(0.0, 0.0, 500.0)
    period_s: float = number(4.0, 0.0, 600.0, lo_open=True)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """A hand disturbance needs a force."""
        if values.get("kind", "none") == "hand" and values.get("amplitude_n", 0.0) <= 0.0:
            return [("amplitude_n", f"{values.get('amplitude_n', 0.0)!r}: kind 'hand' needs amplitude_n > 0")]
        return []


@dataclass(frozen=True)
class EstimatorConfig(Validated):
    """The estimator options of a scenario: the onboard pipeline's, and the travel/slip stage's."""

    average_attitude: bool = same_as(EstimatorOptions, "average_attitude")
    odometry: str = same_as(EstimatorOptions, "odometry")
    attitude_change_threshold_deg: float = same_as(EstimatorOptions, "attitude_change_threshold_deg")
    refine_attitude: bool = same_as(EstimatorOptions, "refine_attitude")
    attitude_sigma_deg: float = same_as(EstimatorOptions, "attitude_sigma_deg")
    average_standing: bool = same_as(EstimatorOptions, "average_standing")
    slip: bool = flag(False, doc="run the travel/slip stage and its alarms (the slip metrics)")
    matcher: str = same_as(SlipOptions, "matcher")
    eq4_lines: int = integer(20, 1, 10_000, doc="lines of the paper's equation 4")


def _criteria(value: Any) -> tuple[Criterion, ...]:
    if not isinstance(value, list | tuple) or not all(isinstance(c, Criterion) for c in value):
        raise BadValueError(f"expected an array of Criterion objects, got {show(value)}")
    return tuple(value)


def _commands(value: Any) -> tuple[ScheduledCommand, ...]:
    if not isinstance(value, list | tuple) or not all(isinstance(c, ScheduledCommand) for c in value):
        raise BadValueError(f"expected an array of ScheduledCommand objects, got {show(value)}")
    return tuple(value)


def _faults(value: Any) -> tuple[FaultEvent, ...]:
    if not isinstance(value, list | tuple) or not all(isinstance(f, FaultEvent) for f in value):
        raise BadValueError(f"expected an array of FaultEvent objects, got {show(value)}")
    return tuple(value)


WORLD_TARGETS = ("world",)
"""Fault targets that act on the simulated world: allowed in both modes."""
HIL_TARGETS = ("lrf", "can", "amu", "tilt", "wheels", "link")
"""Fault targets that act on a device's emulator or the telemetry link: HIL mode only."""


def fault_problems(faults: tuple[FaultEvent, ...], mode: str) -> list[Problem]:
    """A problem for each fault the mode cannot inject (a device or link fault outside HIL mode)."""
    return [(f"faults[{i}].target", f"{fault.target!r}: a {fault.name} fault acts on a device's emulator "
                                    f"or the link, which only mode = \"hil\" runs (this scenario's mode is "
                                    f"{mode!r}); world faults run in both modes")
            for i, fault in enumerate(faults) if fault.target in HIL_TARGETS and mode != "hil"]


def derive_seed(seed: int, component: str) -> int:
    """A seed for one component, derived deterministically from the scenario seed."""
    sequence = np.random.SeedSequence([seed, zlib.crc32(component.encode())])
    return int(sequence.generate_state(1, np.uint32)[0])


@dataclass(frozen=True)
class Scenario(Validated):
    """A whole scenario: the [scenario] keys, one sub-config per table, and the criteria."""

    name: str = text(nonempty=True)
    duration_s: float = number(lo=0.0, hi=3600.0, lo_open=True, doc="the moving part")
    description: str = text("")
    seed: int = integer(0, 0, MAX_SEED)
    mode: str = choice("hil", MODES)
    terrain: TerrainConfig = section(TerrainConfig)
    rover: RoverConfig = section(RoverConfig)
    tilt: TiltConfig = section(TiltConfig)
    slip: SlipConfig = section(SlipConfig)
    attitude_error: AttitudeErrorConfig = section(AttitudeErrorConfig)
    lrf: LrfConfig = section(LrfConfig)
    disturbance: DisturbanceConfig = section(DisturbanceConfig)
    estimator: EstimatorConfig = section(EstimatorConfig)
    faults: tuple[FaultEvent, ...] = custom((), _faults, doc="[[faults]]: the scheduled faults")
    commands: tuple[ScheduledCommand, ...] = custom((), _commands,
                                                    doc="[[commands]]: ground commands sent at their time")
    criteria: tuple[Criterion, ...] = custom((), _criteria)
    source: str = field(default="", compare=False)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """Every criterion's metric is one this scenario's runs produce; every fault and command runs in its
        mode."""
        return (criteria_problems(values["criteria"], values["estimator"], values["mode"], measure=None)
                + fault_problems(values["faults"], values["mode"])
                + command_problems(values["commands"], values["mode"]))

    def faults_for(self, targets: str | tuple[str, ...]) -> tuple[FaultEvent, ...]:
        """The scheduled faults of one target or several (e.g. ``"world"``, ``("link",)``), in file order."""
        wanted = (targets,) if isinstance(targets, str) else tuple(targets)
        return tuple(fault for fault in self.faults if fault.target in wanted)

    def seed_for(self, component: str) -> int:
        """Seed of one random part ("terrain", "lrf", "attitude", "disturbance", ...)."""
        if component == "terrain" and self.terrain.seed is not None:
            return self.terrain.seed
        return derive_seed(self.seed, component)

    def seeds(self) -> dict[str, int]:
        """The seed of every random part the bench knows of (for the record)."""
        return {name: self.seed_for(name) for name in SEEDED}

    def rng(self, component: str) -> np.random.Generator:
        """A numpy Generator seeded for one component."""
        return np.random.default_rng(self.seed_for(component))

    def with_overrides(self, *, seed: int | None = None, mode: str | None = None) -> Scenario:
        """A copy with a new seed (derived seeds follow it) and/or mode."""
        changes: dict[str, Any] = {}
        if seed is not None:
            changes["seed"] = seed
        if mode is not None:
            changes["mode"] = mode
        return dataclasses.replace(self, **changes)


def criteria_problems(criteria: tuple[Criterion, ...], estimator: EstimatorConfig, mode: str,
                      measure: str | None = "scenario") -> list[Problem]:
    """A problem for each criterion whose metric this scenario's runs (or campaign measure) cannot produce."""
    out = []
    for i, criterion in enumerate(criteria):
        for key, name in (("metric", criterion.metric), ("of", criterion.of)):
            why = unavailable(name, slip=estimator.slip, mode=mode, measure=measure) if name else ""
            if why:
                out.append((f"criteria[{i}].{key}", why))
    return out


SECTIONS: dict[str, type] = sections(Scenario)
"""TOML tables that map to a sub-config, by table name."""
SCENARIO_KEYS = ("name", "description", "duration_s", "seed", "mode")
"""Keys of the [scenario] table."""
TABLES = ("scenario", *SECTIONS, "faults", "commands", "criteria")
"""Every top-level table a scenario file may have."""
