"""SCIP 2.0 commands: frozen dataclasses and their encoding (parsing: ``scip_parse``)."""

from __future__ import annotations

import re
from dataclasses import Field, dataclass
from typing import Any, ClassVar

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols.samples import LRF_FIRST_STEP, LRF_LAST_STEP
from estimator.protocols.scip_status import Status

MAX_STRING_CHARS = 16
_STRING_RE = re.compile(r"[A-Za-z0-9 ._+@]*")


class ScipCommandError(ProtocolError):
    """A command line the sensor refuses; ``status`` is the two-character code it answers with."""

    def __init__(self, message: str, status: str, raw: bytes = b"") -> None:
        super().__init__(f"{message} (status {status})", raw=raw)
        self.status = status


@dataclass(frozen=True)
class CommandRules:
    """What the parser accepts: the sensor's step range, bit rates and motor speeds."""

    amin: int = LRF_FIRST_STEP
    amax: int = LRF_LAST_STEP
    bitrates: tuple[int, ...] = (19200, 38400, 57600, 115200, 250000, 500000, 750000)
    max_motor_speed: int = 10

    def __post_init__(self) -> None:
        if not 0 <= self.amin <= self.amax <= 9999:
            raise ConfigError(f"amin={self.amin}, amax={self.amax}: need 0 <= amin <= amax <= 9999")
        if not 0 <= self.max_motor_speed <= 98:
            raise ConfigError(f"max_motor_speed={self.max_motor_speed}: allowed 0..98")


UXM_RULES = CommandRules()
"""Rules of the UXM-30LX-EW (steps LRF_FIRST_STEP..LRF_LAST_STEP, 0..760)."""


class _Command:
    """Common part of every command: the optional ``;string`` (each command's last field), echoed back."""

    NAME: ClassVar[str] = ""
    __dataclass_fields__: ClassVar[dict[str, Field[Any]]]  # every concrete command is a dataclass
    string: str

    def __post_init__(self) -> None:
        _check_string(self.string.encode("ascii", "replace"), config=True)

    def params(self) -> str:
        """Parameter characters after the command name."""
        return ""

    def encode(self) -> bytes:
        """Command line with its LF."""
        tail = f";{self.string}" if self.string else ""
        return f"{self.NAME}{self.params()}{tail}\n".encode("ascii")


@dataclass(frozen=True)
class _Bare(_Command):
    """A command without parameters."""

    string: str = ""


@dataclass(frozen=True)
class VvCommand(_Bare):
    """VV: version information."""

    NAME: ClassVar[str] = "VV"


@dataclass(frozen=True)
class PpCommand(_Bare):
    """PP: sensor parameters."""

    NAME: ClassVar[str] = "PP"


@dataclass(frozen=True)
class IiCommand(_Bare):
    """II: sensor state."""

    NAME: ClassVar[str] = "II"


@dataclass(frozen=True)
class BmCommand(_Bare):
    """BM: laser on."""

    NAME: ClassVar[str] = "BM"


@dataclass(frozen=True)
class QtCommand(_Bare):
    """QT: laser off, stops MD/MS."""

    NAME: ClassVar[str] = "QT"


@dataclass(frozen=True)
class RsCommand(_Bare):
    """RS: reset (also motor speed, bit rate and timer)."""

    NAME: ClassVar[str] = "RS"


@dataclass(frozen=True)
class RtCommand(_Bare):
    """RT: reset keeping motor speed and bit rate."""

    NAME: ClassVar[str] = "RT"


@dataclass(frozen=True)
class RbCommand(_Bare):
    """RB: reboot (sent twice within 1 s)."""

    NAME: ClassVar[str] = "RB"


class _Scan(_Command):
    """Behaviour shared by GD/GS/GE and MD/MS/ME (fields start, end, cluster)."""

    CHARS: ClassVar[int] = 3
    INTENSITY: ClassVar[bool] = False
    start: int
    end: int
    cluster: int

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_range(self, "start", 0, 9999)
        _check_range(self, "end", self.start, 9999)
        _check_range(self, "cluster", 0, 99)

    def params(self) -> str:
        """``SSSSEEEECC``."""
        return f"{self.start:04d}{self.end:04d}{self.cluster:02d}"

    def n_values(self) -> int:
        """Number of range values in one scan (clusters of ``cluster`` steps; 0 counts as 1)."""
        c = max(self.cluster, 1)
        return (self.end - self.start + c) // c


@dataclass(frozen=True)
class GdCommand(_Scan):
    """GD: latest scan, 3-character ranges."""

    NAME: ClassVar[str] = "GD"
    start: int = LRF_FIRST_STEP
    end: int = LRF_LAST_STEP
    cluster: int = 1
    string: str = ""


@dataclass(frozen=True)
class GsCommand(GdCommand):
    """GS: latest scan, 2-character ranges."""

    NAME: ClassVar[str] = "GS"
    CHARS: ClassVar[int] = 2


@dataclass(frozen=True)
class GeCommand(GdCommand):
    """GE: latest scan with intensities."""

    NAME: ClassVar[str] = "GE"
    INTENSITY: ClassVar[bool] = True


@dataclass(frozen=True)
class MdCommand(_Scan):
    """MD: stream scans, 3-character ranges; ``scans`` 0 means until stopped."""

    NAME: ClassVar[str] = "MD"
    start: int = LRF_FIRST_STEP
    end: int = LRF_LAST_STEP
    cluster: int = 1
    skip: int = 0
    scans: int = 0
    string: str = ""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_range(self, "skip", 0, 9)
        _check_range(self, "scans", 0, 99)

    def params(self) -> str:
        """``SSSSEEEECCINN``."""
        return f"{super().params()}{self.skip:d}{self.scans:02d}"

    def echo(self, remaining: int) -> bytes:
        """Echo line of one streamed scan: the scan count replaced by the remaining count (no LF)."""
        if not 0 <= remaining <= 99:
            raise ConfigError(f"remaining={remaining}: allowed 0..99")
        tail = f";{self.string}" if self.string else ""
        return f"{self.NAME}{_Scan.params(self)}{self.skip:d}{remaining:02d}{tail}".encode("ascii")


@dataclass(frozen=True)
class MsCommand(MdCommand):
    """MS: stream scans, 2-character ranges."""

    NAME: ClassVar[str] = "MS"
    CHARS: ClassVar[int] = 2


@dataclass(frozen=True)
class MeCommand(MdCommand):
    """ME: stream scans with intensities."""

    NAME: ClassVar[str] = "ME"
    INTENSITY: ClassVar[bool] = True


class _OneNumber(_Command):
    """Behaviour shared by TM/SS/CR/HS: one integer field FIELD in LO..HI, written with DIGITS digits."""

    FIELD: ClassVar[str] = ""
    LO: ClassVar[int] = 0
    HI: ClassVar[int] = 0
    DIGITS: ClassVar[int] = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_range(self, self.FIELD, self.LO, self.HI)

    def params(self) -> str:
        """The number, zero-padded to DIGITS digits."""
        return f"{getattr(self, self.FIELD):0{self.DIGITS}d}"


@dataclass(frozen=True)
class TmCommand(_OneNumber):
    """TM0 enter time-adjust mode, TM1 read the timer, TM2 leave."""

    NAME: ClassVar[str] = "TM"
    FIELD: ClassVar[str] = "code"
    HI: ClassVar[int] = 2
    code: int = 1
    string: str = ""


@dataclass(frozen=True)
class SsCommand(_OneNumber):
    """SS: change the serial bit rate."""

    NAME: ClassVar[str] = "SS"
    FIELD: ClassVar[str] = "bitrate"
    HI: ClassVar[int] = 999999
    DIGITS: ClassVar[int] = 6
    bitrate: int = 115200
    string: str = ""


@dataclass(frozen=True)
class CrCommand(_OneNumber):
    """CR: motor speed (00 default, 01..10 slower, 99 reset)."""

    NAME: ClassVar[str] = "CR"
    FIELD: ClassVar[str] = "speed"
    HI: ClassVar[int] = 99
    DIGITS: ClassVar[int] = 2
    speed: int = 0
    string: str = ""


@dataclass(frozen=True)
class HsCommand(_OneNumber):
    """HS: high sensitivity off (0) or on (1)."""

    NAME: ClassVar[str] = "HS"
    FIELD: ClassVar[str] = "high"
    HI: ClassVar[int] = 1
    high: int = 0
    string: str = ""


ScipCommand = _Command
"""Base type of every command dataclass."""

COMMANDS: dict[str, type[_Command]] = {
    c.NAME: c
    for c in (VvCommand, PpCommand, IiCommand, BmCommand, QtCommand, RsCommand, RtCommand, RbCommand,
              GdCommand, GsCommand, GeCommand, MdCommand, MsCommand, MeCommand, TmCommand, SsCommand,
              CrCommand, HsCommand)
}
"""Every command the codec knows, by its two-letter name."""


def encode_command(command: _Command) -> bytes:
    """Command line with its LF."""
    return command.encode()


def _check_string(string: bytes, config: bool, raw: bytes = b"") -> None:
    text = string.decode("ascii", "replace")
    if len(string) > MAX_STRING_CHARS:
        if config:
            raise ConfigError(f"string={text!r}: at most {MAX_STRING_CHARS} characters")
        raise ScipCommandError(f"string {text!r} longer than {MAX_STRING_CHARS}", Status.STRING_TOO_LONG,
                               raw=raw)
    if not _STRING_RE.fullmatch(text):
        if config:
            raise ConfigError(f"string={text!r}: allowed letters, digits, space and . _ + @")
        raise ScipCommandError(f"string {text!r} has invalid characters", Status.STRING_INVALID, raw=raw)


def _check_range(obj: object, name: str, lo: int, hi: int) -> None:
    value = getattr(obj, name)
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise ConfigError(f"{type(obj).__name__}.{name}={value!r}: allowed integers {lo}..{hi}")
