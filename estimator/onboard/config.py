"""The onboard program's configuration: one TOML file names every device, the plan and the output folder.

Loaded in one place (``load_config``); swapping the bench's virtual ports for the real devices is an
edit of the ``[lrf]`` url and the ``[can]`` interface/channel of that file.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from estimator.constants import WHEEL_COUNTS_PER_REV, WHEEL_NAMES, WHEEL_RADIUS_M
from estimator.errors import ConfigError
from estimator.slip.alarms import AlarmConfig
from estimator.slip.filter import SlipFilterConfig
from estimator.slip.travel import TravelConfig

CAN_INTERFACES = ("slcan", "socketcan", "virtual")
"""python-can interfaces the onboard program accepts."""
MOVING_PLANS = ("sweep", "hold", "nod")
"""Tilt plans of the moving phase."""


def _bad(owner: str, name: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"{owner}.{name}={value!r}: allowed {allowed}")


def _num(owner: str, name: str, value: Any, lo: float, hi: float, lo_open: bool = False) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value > hi or value < lo or (lo_open and value == lo):
        raise _bad(owner, name, value, f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]")


@dataclass(frozen=True)
class LrfDeviceConfig:
    """The LRF: a pyserial URL (tty/pty path, socket://host:port, loop://) and the scan range."""

    url: str
    timeout_s: float = 0.5
    start_step: int = 0
    end_step: int = 760
    cluster: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.url, str) or not self.url.strip():
            raise _bad("lrf", "url", self.url, "a non-empty port URL")
        _num("lrf", "timeout_s", self.timeout_s, 0.0, 60.0, lo_open=True)
        if not (isinstance(self.start_step, int) and isinstance(self.end_step, int)
                and 0 <= self.start_step <= self.end_step <= 760):
            raise _bad("lrf", "start_step/end_step", (self.start_step, self.end_step),
                       "0 <= start <= end <= 760")
        if not isinstance(self.cluster, int) or not 1 <= self.cluster <= 99:
            raise _bad("lrf", "cluster", self.cluster, "an integer in 1..99")


@dataclass(frozen=True)
class CanConfig:
    """The CAN bus (python-can interface, channel, bit rate) and the motor drivers on it."""

    interface: str
    channel: str
    bitrate: int = 1_000_000
    wheels: tuple[str, ...] = WHEEL_NAMES
    counts_per_rev: int = WHEEL_COUNTS_PER_REV
    extra: dict = field(default_factory=dict)
    silence_s: float = 3.0
    """Wall seconds without any CAN frame after which the bus is declared silent (exit 3)."""

    def __post_init__(self) -> None:
        if self.interface not in CAN_INTERFACES:
            raise _bad("can", "interface", self.interface, ", ".join(CAN_INTERFACES))
        if not isinstance(self.channel, str) or not self.channel.strip():
            raise _bad("can", "channel", self.channel, "a non-empty channel (pty/tty path, can0, ...)")
        if not isinstance(self.bitrate, int) or not 10_000 <= self.bitrate <= 1_000_000:
            raise _bad("can", "bitrate", self.bitrate, "an integer in 10000..1000000")
        wheels = tuple(self.wheels)
        if not wheels or any(w not in WHEEL_NAMES for w in wheels) or len(set(wheels)) != len(wheels):
            raise _bad("can", "wheels", self.wheels, f"distinct names out of {', '.join(WHEEL_NAMES)}")
        object.__setattr__(self, "wheels", wheels)
        if not isinstance(self.counts_per_rev, int) or self.counts_per_rev < 1:
            raise _bad("can", "counts_per_rev", self.counts_per_rev, "a positive integer")
        if not isinstance(self.extra, dict):
            raise _bad("can", "extra", self.extra, "a table of python-can bus options")
        _num("can", "silence_s", self.silence_s, 0.0, 600.0, lo_open=True)


ATTITUDE_INTERFACES = ("can", "serial")
"""Where the onboard reads the AMU: its CAN frames on the [can] bus, or its text line on a serial port."""


@dataclass(frozen=True)
class AttitudeDeviceConfig:
    """The attitude sensor: on the CAN bus (default) or its serial text output on ``url`` at ``baudrate``."""

    interface: str = "can"
    url: str = ""
    baudrate: int = 38400
    silence_s: float = 3.0
    """Serial only: wall seconds without a valid text line after which the port is declared silent."""

    def __post_init__(self) -> None:
        if self.interface not in ATTITUDE_INTERFACES:
            allowed = ", ".join(repr(i) for i in ATTITUDE_INTERFACES)
            raise _bad("attitude", "interface", self.interface, allowed)
        if not isinstance(self.url, str) or (self.interface == "serial" and not self.url.strip()):
            raise _bad("attitude", "url", self.url, "a serial port URL (tty/pty path, socket://...) "
                       "when interface = 'serial'")
        if not isinstance(self.baudrate, int) or not 1200 <= self.baudrate <= 4_000_000:
            raise _bad("attitude", "baudrate", self.baudrate, "an integer in 1200..4000000")
        _num("attitude", "silence_s", self.silence_s, 0.0, 600.0, lo_open=True)


@dataclass(frozen=True)
class PlanConfig:
    """What the rover does: standing reference sweep, then a sweep, hold or nod while driving.

    ``moving``: "sweep" (start_deg -> end_deg once), "hold" (at start_deg) or "nod" (start_deg <->
    end_deg back and forth at rate_deg_s until moving_s ends).
    """

    reference: bool = True
    reference_start_deg: float = 90.0
    reference_end_deg: float = 20.0
    moving: str = "sweep"
    start_deg: float = 90.0
    end_deg: float = 20.0
    rate_deg_s: float = 7.0
    return_rate_deg_s: float = 7.0
    """Rate of the reference sweep and of the moves to the start angle (the motor limit)."""
    speed_m_s: float = 0.02
    stops: tuple[tuple[float, float], ...] = ()
    """Stands of the moving part: [start_s, end_s] from its start, the wheels stopped."""
    moving_s: float = 10.0
    settle_s: float = 0.2
    tolerance_deg: float = 0.05
    max_plan_s: float = 600.0

    def __post_init__(self) -> None:
        if not isinstance(self.reference, bool):
            raise _bad("plan", "reference", self.reference, "true or false")
        if self.moving not in MOVING_PLANS:
            raise _bad("plan", "moving", self.moving, ", ".join(repr(m) for m in MOVING_PLANS))
        for name in ("start_deg", "end_deg", "reference_start_deg", "reference_end_deg"):
            _num("plan", name, getattr(self, name), 20.0, 90.0)
        for name in ("rate_deg_s", "return_rate_deg_s"):
            _num("plan", name, getattr(self, name), 0.0, 7.0, lo_open=True)
        _num("plan", "speed_m_s", self.speed_m_s, 0.0, 0.2)
        _num("plan", "moving_s", self.moving_s, 0.0, 3600.0)
        stops = tuple(tuple(s) for s in self.stops)
        ok = all(len(s) == 2 and 0 <= s[0] < s[1] for s in stops) and all(
            b[0] >= a[1] for a, b in itertools.pairwise(stops))
        if not ok:
            raise _bad("plan", "stops", self.stops, "[[start_s, end_s], ...] with 0 <= start < end, in order")
        object.__setattr__(self, "stops", stops)
        _num("plan", "settle_s", self.settle_s, 0.0, 60.0)
        _num("plan", "tolerance_deg", self.tolerance_deg, 0.0, 5.0, lo_open=True)
        _num("plan", "max_plan_s", self.max_plan_s, 0.0, 86400.0, lo_open=True)
        if self.moving != "hold" and self.start_deg == self.end_deg:
            raise _bad("plan", "end_deg", self.end_deg, f"a value != start_deg for a {self.moving}")


@dataclass(frozen=True)
class EstimatorOptions:
    """Options of the onboard pipeline."""

    average_attitude: bool = False
    odometry: str = "body_forward"
    use_wheels: bool = True
    wheel_radius_m: float = WHEEL_RADIUS_M
    attitude_change_threshold_deg: float = 0.5
    """A line whose measured attitude spreads more than this is flagged (set it above the AMU's noise)."""
    refine_attitude: bool = False
    """Compensate each moving line with the roll and pitch its match against the standing map fits."""
    attitude_sigma_deg: float = 1.0
    """The attitude sensor's 1-sigma error: the prior of the refinement's fit (sensor and scan fused)."""

    def __post_init__(self) -> None:
        for name in ("average_attitude", "use_wheels", "refine_attitude"):
            if not isinstance(getattr(self, name), bool):
                raise _bad("estimator", name, getattr(self, name), "true or false")
        if self.odometry not in ("body_forward", "horizontal"):
            raise _bad("estimator", "odometry", self.odometry, "'body_forward' or 'horizontal'")
        _num("estimator", "wheel_radius_m", self.wheel_radius_m, 0.0, 1.0, lo_open=True)
        _num("estimator", "attitude_change_threshold_deg", self.attitude_change_threshold_deg, 0.0, 30.0)
        _num("estimator", "attitude_sigma_deg", self.attitude_sigma_deg, 0.0, 10.0, lo_open=True)


@dataclass(frozen=True)
class SlipOptions:
    """The onboard travel/slip stage: on or off, matcher by name, the alarms' start-up sigma, the slip filter.

    The defaults are the travel stage's and the filter's own (TravelConfig, SlipFilterConfig): one set,
    declared once. In the TOML table the filter's keys sit beside the others (``[slip] glr_threshold = 25``).
    """

    enabled: bool = False
    matcher: str = TravelConfig.matcher
    alarm_max_sigma: float = TravelConfig.alarm_max_sigma
    """The alarms start once the filter's slip std first falls to this."""
    filter: SlipFilterConfig = field(default_factory=SlipFilterConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise _bad("slip", "enabled", self.enabled, "true or false")
        if not isinstance(self.matcher, str) or not self.matcher:
            raise _bad("slip", "matcher", self.matcher, "a matcher name")
        _num("slip", "alarm_max_sigma", self.alarm_max_sigma, 0.0, 10.0, lo_open=True)
        if not isinstance(self.filter, SlipFilterConfig):
            raise _bad("slip", "filter", self.filter, "a SlipFilterConfig")


def slip_options(table: dict) -> SlipOptions:
    """[slip]: its own keys and the slip filter's, side by side; unknown keys list every valid one."""
    own = [f.name for f in fields(SlipOptions) if f.name != "filter"]
    filt = [f.name for f in fields(SlipFilterConfig)]
    unknown = sorted(set(table) - set(own) - set(filt))
    if unknown:
        raise ConfigError(f"[slip]: unknown keys {unknown}; valid keys: {', '.join(own + filt)}")
    try:
        f = SlipFilterConfig(**{k: v for k, v in table.items() if k in filt})
    except ConfigError as exc:
        raise ConfigError(f"[slip]: {exc}") from None
    return SlipOptions(filter=f, **{k: v for k, v in table.items() if k in own})


def _endpoint(owner: str, name: str, value: Any) -> None:
    host, _, port = value.rpartition(":") if isinstance(value, str) else ("", "", "")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise _bad(owner, name, value, "'host:port' with a port in 1..65535")


@dataclass(frozen=True)
class TelemetryConfig:
    """The telemetry link: downlink UDP destinations, the command port and where the command key is.

    ``send_to``: 'host:port' destinations of every telemetry packet. ``command_port``: UDP port the
    onboard listens on for commands (0: any free one; the bound address is written to
    OUT/endpoints.json). The key (hex text) is read from ``key_file`` or from the environment
    variable ``key_env``; with neither, no command port is opened.
    """

    enabled: bool = True
    send_to: tuple[str, ...] = ("127.0.0.1:10950",)
    command_host: str = "127.0.0.1"
    command_port: int = 10951
    key_file: str = ""
    key_env: str = ""
    health_period_s: float = 1.0
    tiles: bool = True

    def __post_init__(self) -> None:
        for name in ("enabled", "tiles"):
            if not isinstance(getattr(self, name), bool):
                raise _bad("telemetry", name, getattr(self, name), "true or false")
        if isinstance(self.send_to, str) or not isinstance(self.send_to, tuple | list):
            raise _bad("telemetry", "send_to", self.send_to, "a list of 'host:port'")
        object.__setattr__(self, "send_to", tuple(self.send_to))
        for dest in self.send_to:
            _endpoint("telemetry", "send_to", dest)
        if not isinstance(self.command_host, str) or not self.command_host:
            raise _bad("telemetry", "command_host", self.command_host, "a host name or address")
        if not isinstance(self.command_port, int) or not 0 <= self.command_port < 65536:
            raise _bad("telemetry", "command_port", self.command_port, "an integer in 0..65535 (0: any)")
        for name in ("key_file", "key_env"):
            if not isinstance(getattr(self, name), str):
                raise _bad("telemetry", name, getattr(self, name), "a string ('' for none)")
        _num("telemetry", "health_period_s", self.health_period_s, 0.0, 60.0, lo_open=True)


@dataclass(frozen=True)
class OnboardConfig:
    """The whole onboard configuration."""

    lrf: LrfDeviceConfig
    can: CanConfig
    output_dir: str
    plan: PlanConfig = field(default_factory=PlanConfig)
    estimator: EstimatorOptions = field(default_factory=EstimatorOptions)
    slip: SlipOptions = field(default_factory=SlipOptions)
    alarm: AlarmConfig = field(default_factory=AlarmConfig)
    """Stuck-risk thresholds (caution/warning/stuck), persistence and hysteresis."""
    telemetry: TelemetryConfig = field(default_factory=TelemetryConfig)
    attitude: AttitudeDeviceConfig = field(default_factory=AttitudeDeviceConfig)
    poll_s: float = 0.005
    record_receive_times: bool = False
    """Benchmarks only: note the monotonic clock when each line is decoded (never used as data time)."""

    def __post_init__(self) -> None:
        if not isinstance(self.record_receive_times, bool):
            raise _bad("onboard", "record_receive_times", self.record_receive_times, "true or false")
        if not isinstance(self.output_dir, str) or not self.output_dir.strip():
            raise _bad("output", "dir", self.output_dir, "a non-empty folder path")
        _num("onboard", "poll_s", self.poll_s, 0.0, 1.0)


_SECTIONS = {"lrf": LrfDeviceConfig, "can": CanConfig, "plan": PlanConfig, "estimator": EstimatorOptions,
             "slip": SlipOptions, "alarm": AlarmConfig, "telemetry": TelemetryConfig,
             "attitude": AttitudeDeviceConfig}


def _section(cls: type, table: Any, name: str) -> Any:
    if not isinstance(table, dict):
        raise ConfigError(f"[{name}]: expected a table, got {table!r}")
    if cls is SlipOptions:
        return slip_options(table)
    valid = [f.name for f in fields(cls)]
    unknown = sorted(set(table) - set(valid))
    if unknown:
        raise ConfigError(f"[{name}]: unknown keys {unknown}; valid keys: {', '.join(valid)}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
    try:
        return cls(**values)
    except TypeError as exc:
        raise ConfigError(f"[{name}]: {exc}") from None


def config_from_dict(data: dict, source: str = "<config>") -> OnboardConfig:
    """Build the config from a parsed TOML document."""
    known = {*_SECTIONS, "output", "onboard"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{source}: unknown tables {unknown}; valid: {', '.join(sorted(known))}")
    for required in ("lrf", "can", "output"):
        if required not in data:
            raise ConfigError(f"{source}: missing table [{required}]")
    try:
        parts = {name: _section(cls, data[name], name) for name, cls in _SECTIONS.items() if name in data}
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    output = data["output"]
    if not isinstance(output, dict) or set(output) != {"dir"}:
        raise ConfigError(f"{source}: [output] must have exactly the key 'dir', got {output!r}")
    onboard = data.get("onboard", {})
    if not isinstance(onboard, dict) or not set(onboard) <= {"poll_s", "record_receive_times"}:
        raise ConfigError(f"{source}: [onboard] may only have poll_s, record_receive_times; got {onboard!r}")
    return OnboardConfig(output_dir=output["dir"], **parts, **onboard)


def load_config(path: str | Path) -> OnboardConfig:
    """Read and validate the onboard TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the onboard config: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a text file (not UTF-8 at byte {exc.start}); "
                          "the onboard config is a TOML text file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    return config_from_dict(data, str(path))
