"""Parsing SCIP 2.0 command lines, with the status code the sensor answers for each kind of bad line."""

from __future__ import annotations

from collections.abc import Callable

from estimator.protocols.scip_commands import (
    COMMANDS,
    UXM_RULES,
    CommandRules,
    CrCommand,
    GdCommand,
    GeCommand,
    GsCommand,
    HsCommand,
    MdCommand,
    MeCommand,
    MsCommand,
    ScipCommandError,
    SsCommand,
    TmCommand,
    _Bare,
    _check_string,
    _Command,
)
from estimator.protocols.scip_status import (
    BitRateStatus,
    MotorSpeedStatus,
    ScanStatus,
    SensitivityStatus,
    Status,
    TimeStatus,
)

_Parser = Callable[[type[_Command], str, str, CommandRules, bytes], _Command]


def parse_command(line: bytes, rules: CommandRules = UXM_RULES) -> _Command:
    """Parse one command line (without its LF) or raise ScipCommandError with the answer's status code."""
    line = line.rstrip(b"\r\n")
    body, sep, string = line.partition(b";")
    if sep:
        _check_string(string, config=False, raw=line)
    name = body[:2].decode("ascii", "replace")
    cls = COMMANDS.get(name)
    if cls is None:
        raise ScipCommandError(f"undefined command {line!r}", Status.UNDEFINED, raw=line)
    params = body[2:].decode("ascii", "replace")
    text = string.decode("ascii")
    return _PARSERS.get(cls, _parse_bare)(cls, params, text, rules, line)


def _parse_bare(cls: type[_Command], params: str, text: str, rules: CommandRules, raw: bytes) -> _Command:
    _check_length(params, 0, raw)
    if not issubclass(cls, _Bare):
        raise TypeError(f"{cls.__name__} takes parameters")
    return cls(string=text)


def _parse_scan(cls: type[_Command], params: str, text: str, rules: CommandRules, raw: bytes) -> _Command:
    stream = issubclass(cls, MdCommand)  # else GD/GS/GE
    _check_length(params, 13 if stream else 10, raw)
    start = _number(params[0:4], ScanStatus.START_NOT_NUMERIC, "start step", raw)
    end = _number(params[4:8], ScanStatus.END_NOT_NUMERIC, "end step", raw)
    cluster = _number(params[8:10], ScanStatus.CLUSTER_NOT_NUMERIC, "cluster count", raw)
    if not (rules.amin <= end <= rules.amax and rules.amin <= start <= rules.amax):
        raise ScipCommandError(f"steps {start}..{end} outside {rules.amin}..{rules.amax}",
                               ScanStatus.OUT_OF_RANGE, raw=raw)
    if end < start:
        raise ScipCommandError(f"end step {end} < start step {start}", ScanStatus.END_BEFORE_START, raw=raw)
    if issubclass(cls, MdCommand):
        skip = _number(params[10:11], ScanStatus.SKIP_NOT_NUMERIC, "scan interval", raw)
        scans = _number(params[11:13], ScanStatus.SCANS_NOT_NUMERIC, "number of scans", raw)
        return cls(start, end, cluster, skip, scans, string=text)
    if not issubclass(cls, GdCommand):
        raise TypeError(f"{cls.__name__} is no scan command")
    return cls(start, end, cluster, string=text)


def _parse_tm(cls: type[_Command], params: str, text: str, rules: CommandRules, raw: bytes) -> _Command:
    _check_length(params, 1, raw)
    if params not in ("0", "1", "2"):
        raise ScipCommandError(f"TM control code {params!r} not 0, 1 or 2", TimeStatus.BAD_CODE, raw=raw)
    return TmCommand(int(params), string=text)


def _parse_ss(cls: type[_Command], params: str, text: str, rules: CommandRules, raw: bytes) -> _Command:
    _check_length(params, 6, raw)
    bitrate = _number(params, BitRateStatus.NOT_NUMERIC, "bit rate", raw)
    if bitrate not in rules.bitrates:
        raise ScipCommandError(f"bit rate {bitrate} not one of {rules.bitrates}", BitRateStatus.NOT_ALLOWED,
                               raw=raw)
    return SsCommand(bitrate, string=text)


def _parse_cr(cls: type[_Command], params: str, text: str, rules: CommandRules, raw: bytes) -> _Command:
    _check_length(params, 2, raw)
    speed = _number(params, MotorSpeedStatus.NOT_NUMERIC, "motor speed", raw)
    if speed > rules.max_motor_speed and speed != 99:
        raise ScipCommandError(f"motor speed {speed} not 0..{rules.max_motor_speed} or 99",
                               MotorSpeedStatus.OUT_OF_RANGE, raw=raw)
    return CrCommand(speed, string=text)


def _parse_hs(cls: type[_Command], params: str, text: str, rules: CommandRules, raw: bytes) -> _Command:
    _check_length(params, 1, raw)
    if params not in ("0", "1"):
        raise ScipCommandError(f"HS parameter {params!r} not 0 or 1", SensitivityStatus.BAD_PARAMETER,
                               raw=raw)
    return HsCommand(int(params), string=text)


_PARSERS: dict[type[_Command], _Parser] = {
    **{c: _parse_scan for c in (GdCommand, GsCommand, GeCommand, MdCommand, MsCommand, MeCommand)},
    TmCommand: _parse_tm,
    SsCommand: _parse_ss,
    CrCommand: _parse_cr,
    HsCommand: _parse_hs,
}


def _check_length(params: str, n: int, raw: bytes) -> None:
    if len(params) < n:
        raise ScipCommandError(f"command {raw!r} too short ({len(params)} of {n} parameter characters)",
                               Status.TOO_SHORT,
                               raw=raw)
    if len(params) > n:
        raise ScipCommandError(f"command {raw!r} too long ({len(params)} of {n} parameter characters)",
                               Status.TOO_LONG,
                               raw=raw)


def _number(text: str, status: str, what: str, raw: bytes) -> int:
    if not (text.isascii() and text.isdigit()):
        raise ScipCommandError(f"{what} {text!r} is not numeric", status, raw=raw)
    return int(text)
