"""SCIP 2.0 status codes by name: the two characters after a reply's echo line.

A code means different things to different commands ("01" is a start step that is not a number to
MD, a laser malfunction to BM, a bad control code to TM), so the codes come in one enum for the
answers any command may give and one per command family. Members are strings: they compare equal
to the code on the wire and format as it (``f"{Status.OK}" == "00"``). Meanings from Hokuyo's SCIP
2.0 specification (C-42-03320B) and the UXM-30LX-E captures; codes 21-49 (a stream stopped), 50-97
(a hardware fault) and 98 (recovered) are not produced by the emulator and are not named.
"""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    """Answers of any command."""

    OK = "00"
    SCAN = "99"
    """A streamed scan (MD, MS, ME) follows: the status of every scan of a stream."""
    TOO_SHORT = "0C"
    """Fewer parameter characters than the command takes."""
    TOO_LONG = "0D"
    """More parameter characters than the command takes (not after ';')."""
    UNDEFINED = "0E"
    """No such command."""
    STRING_TOO_LONG = "0G"
    """The string after ';' is longer than 16 characters."""
    STRING_INVALID = "0H"
    """The string after ';' has a character outside letters, digits, space and ``. _ + @``."""
    ABNORMAL = "0L"
    """The sensor is in an abnormal state: every command but RB is refused until RB twice."""
    UNSTABLE = "0M"
    """A streamed scan was not measured (unstable): clients skip it."""
    DENIED = "10"
    """The command is not allowed now: the laser is off for GD, or the sensor is in time-adjust mode."""


class ScanStatus(StrEnum):
    """Refusals of the scan commands' parameters (MD, MS, ME, GD, GS, GE)."""

    START_NOT_NUMERIC = "01"
    END_NOT_NUMERIC = "02"
    CLUSTER_NOT_NUMERIC = "03"
    OUT_OF_RANGE = "04"
    """The start or end step lies outside AMIN..AMAX."""
    END_BEFORE_START = "05"
    SKIP_NOT_NUMERIC = "06"
    SCANS_NOT_NUMERIC = "07"


class LaserStatus(StrEnum):
    """Answers of BM (laser on) besides OK."""

    MALFUNCTION = "01"
    ALREADY_ON = "02"


class TimeStatus(StrEnum):
    """Answers of TM0/TM1/TM2 (time-adjust mode) besides OK."""

    BAD_CODE = "01"
    """The control code is not 0, 1 or 2."""
    ALREADY_IN = "02"
    """TM0 while in time-adjust mode."""
    ALREADY_OUT = "03"
    """TM2 while not in time-adjust mode."""
    NOT_IN_MODE = "04"
    """TM1 (read the timer) outside time-adjust mode."""


class BitRateStatus(StrEnum):
    """Answers of SS (serial bit rate) besides OK."""

    NOT_NUMERIC = "01"
    NOT_ALLOWED = "02"
    """A bit rate the sensor does not offer."""
    ALREADY_SET = "03"
    UNSUPPORTED = "04"
    """No serial line (a TCP connection)."""


class MotorSpeedStatus(StrEnum):
    """Answers of CR (motor speed) besides OK."""

    NOT_NUMERIC = "01"
    OUT_OF_RANGE = "02"
    UNSUPPORTED = "04"
    """The model does not change its speed: the real UTM and UXM-E answer every CR so."""


class SensitivityStatus(StrEnum):
    """Answers of HS (high sensitivity) besides OK."""

    BAD_PARAMETER = "01"
    """The parameter is not 0 or 1."""
    ALREADY_SET = "02"


class RebootStatus(StrEnum):
    """Answers of RB (reboot) besides OK."""

    ARMED = "01"
    """The first RB: a second within the reboot window (1 s) reboots, answered OK."""


ALL_CODES: tuple[type[StrEnum], ...] = (Status, ScanStatus, LaserStatus, TimeStatus, BitRateStatus,
                                        MotorSpeedStatus, SensitivityStatus, RebootStatus)
"""Every enum of codes (for the documentation and the tests)."""
