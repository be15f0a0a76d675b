"""The onboard program's configuration: one TOML file names every device, the plan and the output folder.

Loaded in one place (``load_config``); swapping the bench's virtual ports for the real devices is an
edit of the ``[lrf]`` url and the ``[can]`` interface/channel of that file.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from estimator.constants import LRF_STEPS, WHEEL_COUNTS_PER_REV, WHEEL_NAMES, WHEEL_RADIUS_M
from estimator.errors import ConfigError
from estimator.mapping.odometry import FORWARD_MODES
from estimator.protocols.endpoints import ENDPOINT_PATTERN, endpoint_rule, parse_endpoint
from estimator.slip.alarms import AlarmConfig
from estimator.slip.filter import SlipFilterConfig
from estimator.slip.matching import MATCHERS
from estimator.slip.travel import TravelConfig
from estimator.validation import (
    REQUIRED,
    BadValueError,
    Problem,
    Validated,
    check_number,
    check_table,
    choice,
    custom,
    field_specs,
    flag,
    format_problems,
    integer,
    loads_toml,
    number,
    same_as,
    section,
    sections,
    show,
    text,
)

CAN_INTERFACES = ("slcan", "socketcan", "virtual")
"""python-can interfaces the onboard program accepts."""
TILT_PLANS = ("sweep", "hold", "nod")
"""Tilt plans of the moving phase: one pass start_deg -> end_deg, held at start_deg, or nod start <-> end."""
SWEEPING_PLANS = tuple(plan for plan in TILT_PLANS if plan != "hold")
"""The tilt plans that move the LRF ("sweep", "nod"): they need end_deg != start_deg."""


def _wheels(value: Any) -> tuple[str, ...]:
    """Distinct wheel names out of WHEEL_NAMES (at least one)."""
    names = tuple(value) if isinstance(value, list | tuple) else None
    if not names or any(w not in WHEEL_NAMES for w in names) or len(set(names)) != len(names):
        raise BadValueError(f"{show(value)}: expected distinct names out of {', '.join(WHEEL_NAMES)}")
    return names


def _bus_options(value: Any) -> dict[str, Any]:
    """A table of python-can bus options, passed to ``can.Bus`` as they are."""
    if not isinstance(value, Mapping):
        raise BadValueError(f"expected a table of python-can bus options, got {show(value)}")
    return dict(value)


@dataclass(frozen=True)
class LrfDeviceConfig(Validated):
    """The LRF: a pyserial URL (tty/pty path, socket://host:port, loop://) and the scan range."""

    url: str = text(REQUIRED, nonempty=True, doc="pyserial URL of the LRF port")
    timeout_s: float = number(0.5, 0.0, 60.0, lo_open=True)
    start_step: int = integer(0, 0, LRF_STEPS - 1)
    end_step: int = integer(LRF_STEPS - 1, 0, LRF_STEPS - 1)
    cluster: int = integer(1, 1, 99)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The scan range runs forward."""
        if values["start_step"] > values["end_step"]:
            return [("end_step", f"{values['end_step']!r}: must be >= start_step ({values['start_step']!r})")]
        return []


@dataclass(frozen=True)
class CanConfig(Validated):
    """The CAN bus (python-can interface, channel, bit rate) and the motor drivers on it."""

    interface: str = choice(REQUIRED, CAN_INTERFACES)
    channel: str = text(REQUIRED, nonempty=True, doc="pty/tty path of an SLCAN adapter, can0, ...")
    bitrate: int = integer(1_000_000, 10_000, 1_000_000)
    wheels: tuple[str, ...] = custom(WHEEL_NAMES, _wheels, schema={
        "type": "array", "items": {"enum": list(WHEEL_NAMES)}, "uniqueItems": True, "minItems": 1})
    counts_per_rev: int = integer(WHEEL_COUNTS_PER_REV, 1)
    extra: dict[str, Any] = custom({}, _bus_options, schema={"type": "object"}, doc="python-can bus options")
    silence_s: float = number(3.0, 0.0, 600.0, lo_open=True,
                              doc="wall seconds without any CAN frame after which the bus is silent (exit 3)")


ATTITUDE_INTERFACES = ("can", "serial")
"""Where the onboard reads the AMU: its CAN frames on the [can] bus, or its text line on a serial port."""


@dataclass(frozen=True)
class AttitudeDeviceConfig(Validated):
    """The attitude sensor: on the CAN bus (default) or its serial text output on ``url`` at ``baudrate``."""

    interface: str = choice("can", ATTITUDE_INTERFACES)
    url: str = text("", doc="serial port URL (tty/pty path, socket://...) when interface = 'serial'")
    baudrate: int = integer(38400, 1200, 4_000_000)
    silence_s: float = number(3.0, 0.0, 600.0, lo_open=True,
                              doc="serial only: wall seconds without a valid line before the port is silent")
    device_silence_s: float = number(
        3.0, 0.0, 600.0, lo_open=True,
        doc="CAN only: device seconds of the motor statuses' clock without an AMU sample while the motor "
            "drivers report, after which the AMU is silent (exit 3); its start is re-sent each second before")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """A serial AMU needs its port."""
        if values["interface"] == "serial" and not values["url"].strip():
            return [("url", f"{values['url']!r}: interface 'serial' needs a serial port URL")]
        return []


STOPS_SCHEMA = {"type": "array", "items": {"type": "array", "items": {"type": "number", "minimum": 0.0},
                                           "minItems": 2, "maxItems": 2}}
"""JSON Schema of ``stop_intervals`` (the order is checked by the loader only)."""


def stop_intervals(value: Any) -> tuple[tuple[float, float], ...]:
    """Array of [start_s, end_s] stands of the moving part: 0 <= start < end, each after the previous one."""
    if not isinstance(value, list | tuple):
        raise BadValueError(f"expected an array of [start_s, end_s] pairs, got {show(value)}")
    out: list[tuple[float, float]] = []
    for i, item in enumerate(value):
        if not isinstance(item, list | tuple) or len(item) != 2:
            raise BadValueError(f"entry {i} {show(item)}: expected a pair [start_s, end_s]")
        a, b = check_number(item[0], 0.0), check_number(item[1], 0.0)
        if b <= a or (out and a < out[-1][1]):
            raise BadValueError(f"entry {i} {show(item)}: stands need start < end, each after the previous "
                                "one (seconds from the start of the moving part)")
        out.append((a, b))
    return tuple(out)



@dataclass(frozen=True)
class PlanConfig(Validated):
    """What the rover does: standing reference sweep, then a sweep, hold or nod while driving.

    ``moving``: "sweep" (start_deg -> end_deg once), "hold" (at start_deg) or "nod" (start_deg <->
    end_deg back and forth at rate_deg_s until moving_s ends).
    """

    reference: bool = flag(True, doc="a standing reference sweep first")
    reference_start_deg: float = number(90.0, 20.0, 90.0)
    reference_end_deg: float = number(20.0, 20.0, 90.0)
    moving: str = choice("sweep", TILT_PLANS)
    start_deg: float = number(90.0, 20.0, 90.0)
    end_deg: float = number(20.0, 20.0, 90.0)
    rate_deg_s: float = number(7.0, 0.0, 7.0, lo_open=True)
    return_rate_deg_s: float = number(7.0, 0.0, 7.0, lo_open=True,
                                      doc="rate of the reference sweep and of the moves to the start angle")
    speed_m_s: float = number(0.02, 0.0, 0.2)
    stops: tuple[tuple[float, float], ...] = custom(
        (), stop_intervals, schema=STOPS_SCHEMA,
        doc="stands of the moving part: [start_s, end_s] from its start, the wheels stopped")
    moving_s: float = number(10.0, 0.0, 3600.0)
    settle_s: float = number(0.2, 0.0, 60.0)
    tolerance_deg: float = number(0.05, 0.0, 5.0, lo_open=True)
    command_retry_s: float = number(0.5, 0.0, 60.0, lo_open=True,
                                    doc="device seconds a tilt command may go unanswered (the tilt not "
                                        "moving toward its target) before it is sent again")
    max_plan_s: float = number(600.0, 0.0, 86400.0, lo_open=True)

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """A sweep or a nod needs distinct start and end angles."""
        if values["moving"] in SWEEPING_PLANS and values["start_deg"] == values["end_deg"]:
            return [("end_deg", f"{values['end_deg']!r}: a {values['moving']} needs end_deg != start_deg")]
        return []


@dataclass(frozen=True)
class EstimatorOptions(Validated):
    """Options of the onboard pipeline."""

    average_attitude: bool = flag(False, doc="compensate each line with its mean attitude")
    odometry: str = choice("body_forward", tuple(FORWARD_MODES), doc="direction the wheel travel advances")
    use_wheels: bool = flag(True)
    wheel_radius_m: float = number(WHEEL_RADIUS_M, 0.0, 1.0, lo_open=True)
    attitude_change_threshold_deg: float = number(
        0.5, 0.0, 30.0, doc="a line whose measured attitude spreads more than this is flagged "
                            "(set it above the AMU's noise)")
    refine_attitude: bool = flag(
        False, doc="compensate each moving line with the roll and pitch its match on the standing map fits")
    attitude_sigma_deg: float = number(
        1.0, 0.0, 10.0, lo_open=True,
        doc="the attitude sensor's 1-sigma error: the prior of the refinement's fit (sensor and scan fused)")
    average_standing: bool = flag(TravelConfig.average_standing,
                                  doc="compensate the standing reference scan with its mean attitude")


@dataclass(frozen=True)
class SlipOptions(Validated):
    """The onboard travel/slip stage: on or off, matcher by name, the alarms' start-up sigma, the slip filter.

    The defaults are the travel stage's and the filter's own (TravelConfig, SlipFilterConfig): one set,
    declared once. In the TOML table the filter's keys sit beside the others (``[slip] glr_threshold = 25``).
    """

    enabled: bool = flag(False)
    matcher: str = choice(TravelConfig.matcher, tuple(MATCHERS), doc="matcher by registry name")
    alarm_max_sigma: float = number(TravelConfig.alarm_max_sigma, 0.0, 10.0, lo_open=True,
                                    doc="the alarms start once the filter's slip std first falls to this")
    map_fusion: bool = flag(False, doc="fuse confident moving lines into the reference map ahead of the "
                                       "rover (estimator.slip.map_fusion)")
    resweep_after_m: float = number(0.0, 0.0, 20.0, doc="a new standing reference sweep taken by the onboard "
                                    "once the matched travel since the last one reaches this (m); 0: never")
    filter: SlipFilterConfig = section(SlipFilterConfig, doc="the slip filter; its keys sit in [slip]")


SCHEDULE_LEVELS = ("caution", "warning", "stuck")
"""Stuck-risk levels a tilt schedule can narrow the nod from (estimator.slip.alarms.Level by name)."""


@dataclass(frozen=True)
class TiltScheduleConfig(Validated):
    """The tilt chosen for the slip (estimator/onboard/tilt_schedule.py): the moving nod narrowed to the near
    ground while the stuck risk is at ``narrow_at`` or above, and widened to the plan's again once the risk
    has stayed below it for ``widen_after_s`` and the narrow nod has lasted ``min_hold_s``.

    The near range's defaults (20..35 deg) are derived on docs/onboard.md (tilt chosen for the slip).
    """

    enabled: bool = flag(False, doc="narrow the moving nod to near_start_deg..near_end_deg while the stuck "
                                    "risk is high (needs [plan] moving = 'nod' and [slip] enabled)")
    narrow_at: str = choice("caution", SCHEDULE_LEVELS, doc="the stuck-risk level from which the nod narrows")
    near_start_deg: float = number(35.0, 20.0, 90.0, doc="one end of the narrow nod (deg from the downward "
                                                         "vertical)")
    near_end_deg: float = number(20.0, 20.0, 90.0, doc="its other end")
    min_hold_s: float = number(5.0, 0.0, 600.0, doc="device seconds the narrow nod lasts at least")
    widen_after_s: float = number(2.0, 0.0, 600.0, doc="device seconds the risk must stay below narrow_at "
                                                       "before the nod widens again")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """The narrow nod has two distinct ends."""
        if values["near_start_deg"] == values["near_end_deg"]:
            return [("near_end_deg", f"{values['near_end_deg']!r}: the narrow nod needs near_end_deg != "
                                     "near_start_deg")]
        return []


def schedule_problems(cfg: OnboardConfig) -> list[Problem]:
    """A tilt schedule narrows a nod, from the slip stage's alarms, to ground inside the reference sweep."""
    sched, plan = cfg.tilt_schedule, cfg.plan
    if not sched.enabled:
        return []
    problems: list[Problem] = []
    if plan.moving != "nod":
        problems.append(("tilt_schedule.enabled", f"true needs [plan] moving = 'nod' (it narrows the moving "
                                                  f"nod); moving is {plan.moving!r}"))
    if not cfg.slip.enabled:
        problems.append(("tilt_schedule.enabled", "true needs [slip] enabled = true (the stuck risk is the "
                                                  "slip stage's alarms)"))
    lo, hi = sorted((plan.reference_start_deg, plan.reference_end_deg))
    for key in ("near_start_deg", "near_end_deg"):
        angle = getattr(sched, key)
        if plan.reference and not lo <= angle <= hi:
            problems.append((f"tilt_schedule.{key}", f"{angle!r}: outside the reference sweep; allowed "
                                                     f"{lo!r} <= value <= {hi!r} (the lines are matched on "
                                                     "its map)"))
    return problems


def resweep_problems(cfg: OnboardConfig) -> list[Problem]:
    """A resweep after some travel needs the slip stage (its travel) and a plan with a reference sweep."""
    if cfg.slip.resweep_after_m <= 0.0:
        return []
    problems: list[Problem] = []
    if not cfg.slip.enabled:
        problems.append(("slip.resweep_after_m", "a value above 0 needs [slip] enabled = true (the travel is "
                                                 "the slip stage's)"))
    if not cfg.plan.reference:
        problems.append(("slip.resweep_after_m", "a value above 0 needs a plan with a reference sweep"))
    return problems


SLIP_OWN_KEYS = ("enabled", "matcher", "alarm_max_sigma", "map_fusion", "resweep_after_m")
"""Keys of [slip] that are SlipOptions' own; the others are the slip filter's (SlipFilterConfig)."""


def _slip_table(table: Any) -> tuple[dict[str, Any], list[Problem]]:
    """[slip]: its own keys and the slip filter's side by side; an unknown key lists every valid one."""
    if not isinstance(table, Mapping):
        return {}, [("slip", f"expected a table, got {show(table)}")]
    filt = tuple(field_specs(SlipFilterConfig))
    valid = ", ".join((*SLIP_OWN_KEYS, *filt))
    problems = [(f"slip.{k}", f"unknown key; valid keys: {valid}") for k in table
                if k not in (*SLIP_OWN_KEYS, *filt)]
    own, found = check_table(SlipOptions, {k: v for k, v in table.items() if k in SLIP_OWN_KEYS}, "slip",
                             SLIP_OWN_KEYS)
    problems += found
    values, found = check_table(SlipFilterConfig, {k: v for k, v in table.items() if k in filt}, "slip")
    problems += found
    if not problems:
        own["filter"] = SlipFilterConfig(**values)
    return own, problems


def _endpoints(value: Any) -> tuple[str, ...]:
    """A list of 'host:port' destinations (estimator.protocols.endpoints: a port in 1..65535)."""
    if isinstance(value, str) or not isinstance(value, list | tuple):
        raise BadValueError(f"{show(value)}: expected a list of {endpoint_rule()}")
    for dest in value:
        try:
            parse_endpoint(dest)
        except ConfigError as exc:
            raise BadValueError(str(exc)) from None
    return tuple(value)


def _hosts(value: Any) -> tuple[str, ...]:
    """A list of host addresses (the sources commands are taken from)."""
    if isinstance(value, str) or not isinstance(value, list | tuple) or \
            not all(isinstance(h, str) and h.strip() for h in value):
        raise BadValueError(f"{show(value)}: expected a list of host addresses, e.g. [\"127.0.0.1\"]")
    return tuple(value)


@dataclass(frozen=True)
class TelemetryConfig(Validated):
    """The telemetry link: downlink UDP destinations, the command port and where the command key is.

    ``send_to``: 'host:port' destinations of every telemetry packet. ``command_port``: UDP port the
    onboard listens on for commands (0: any free one; the bound address is written to
    OUT/endpoints.json). The key (hex text) is read from ``key_file`` or from the environment
    variable ``key_env``; with neither, no command port is opened. ``command_from``: the only source
    addresses commands are taken from (empty: any; the tag authenticates). ``replay_state_file``: the
    command window kept across restarts ('' for OUT/replay_window.json; docs/link.md).
    """

    enabled: bool = flag(True)
    send_to: tuple[str, ...] = custom(("127.0.0.1:10950",), _endpoints, schema={
        "type": "array", "items": {"type": "string", "pattern": ENDPOINT_PATTERN}},
        doc="'host:port' destinations of every telemetry packet")
    command_host: str = text("127.0.0.1", nonempty=True, doc="a host name or address")
    command_port: int = integer(10951, 0, 65535, doc="UDP port for commands (0: any free one)")
    key_file: str = text("", doc="file (mode 0600) holding the command key as hex, or ID:HEX lines "
                                 "('' for none)")
    key_env: str = text("", doc="environment variable holding the command key ('' for none)")
    command_from: tuple[str, ...] = custom((), _hosts, schema={"type": "array", "items": {"type": "string"}},
                                           doc="source addresses commands are taken from (empty: any)")
    replay_state_file: str = text("", doc="the command window kept across restarts ('' for "
                                          "OUT/replay_window.json)")
    health_period_s: float = number(1.0, 0.0, 60.0, lo_open=True)
    tiles: bool = flag(True)


@dataclass(frozen=True)
class OutputTable(Validated):
    """Where the onboard program writes its results."""

    dir: str = text(REQUIRED, nonempty=True, doc="output folder")


@dataclass(frozen=True)
class OnboardConfig(Validated):
    """The whole onboard configuration."""

    lrf: LrfDeviceConfig = section(LrfDeviceConfig, required=True)
    can: CanConfig = section(CanConfig, required=True)
    output_dir: str = same_as(OutputTable, "dir")
    plan: PlanConfig = section(PlanConfig)
    estimator: EstimatorOptions = section(EstimatorOptions)
    slip: SlipOptions = section(SlipOptions)
    alarm: AlarmConfig = section(AlarmConfig, doc="stuck-risk thresholds, persistence and hysteresis")
    telemetry: TelemetryConfig = section(TelemetryConfig)
    attitude: AttitudeDeviceConfig = section(AttitudeDeviceConfig)
    tilt_schedule: TiltScheduleConfig = section(TiltScheduleConfig, doc="the moving nod narrowed to the near "
                                                                        "ground while the stuck risk is high")
    poll_s: float = number(0.005, 0.0, 1.0)


ONBOARD_KEYS = ("poll_s",)
"""Keys of the [onboard] table."""
REQUIRED_TABLES = ("lrf", "can", "output")
"""Tables every onboard config has."""


def config_from_dict(data: Mapping[str, Any], source: str = "<config>") -> OnboardConfig:
    """Build the config from a parsed TOML document; every problem of the file in one ConfigError."""
    tables = {**sections(OnboardConfig), "output": OutputTable}
    problems: list[Problem] = [(key, f"unknown table; valid tables: {', '.join([*tables, 'onboard'])}")
                               for key in data if key not in (*tables, "onboard")]
    problems += [(name, "missing required table") for name in REQUIRED_TABLES if name not in data]
    values: dict[str, dict[str, Any]] = {}
    for name, cls in tables.items():
        if name in data:
            values[name], found = _slip_table(data[name]) if cls is SlipOptions else check_table(
                cls, data[name], name)
            problems += found
    onboard, found = check_table(OnboardConfig, data.get("onboard", {}), "onboard", ONBOARD_KEYS)
    problems += found
    if problems:
        raise ConfigError(format_problems(source, problems))
    output = values.pop("output")
    parts = {name: sections(OnboardConfig)[name](**table) for name, table in values.items()}
    cfg = OnboardConfig(output_dir=output["dir"], **parts, **onboard)
    if problems := schedule_problems(cfg) + resweep_problems(cfg):
        raise ConfigError(format_problems(source, problems))
    return cfg


def read_config_toml(path: str | Path) -> dict[str, Any]:
    """The onboard TOML file parsed, not yet validated; a ConfigError naming the file if unreadable."""
    path = Path(path)
    try:
        return loads_toml(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the onboard config: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a text file (not UTF-8 at byte {exc.start}); "
                          "the onboard config is a TOML text file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc


def load_config(path: str | Path) -> OnboardConfig:
    """Read and validate the onboard TOML file."""
    return config_from_dict(read_config_toml(path), str(path))
