"""The project's one error tree."""

from __future__ import annotations

import errno


class RoverError(Exception):
    """Base of every error the project raises on purpose."""


class ConfigError(RoverError, ValueError):
    """A configuration or scenario value is missing, unknown, of the wrong type or out of range."""


class DeviceError(RoverError):
    """A device misbehaved; keeps the raw bytes that caused the error."""

    def __init__(self, message: str, raw: bytes = b"") -> None:
        super().__init__(message)
        self.raw = raw


class ProtocolError(DeviceError):
    """Bytes that do not decode under the protocol (bad checksum, framing, field)."""


class DeviceTimeout(DeviceError, TimeoutError):
    """A device did not answer in time."""


class PortError(DeviceError, OSError):
    """A port (pty, tty, socket) could not be opened or vanished."""


class NoEstimate(RoverError):
    """An estimator could not produce a value; carries the reason."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class PacketError(ProtocolError):
    """A telemetry or command packet that does not decode; ``reason`` is a short code for counting.

    Reasons: ``truncated`` (shorter than its header or length field), ``bad_length`` (length field
    or size does not fit the kind), ``unknown_apid``, ``malformed`` (header or field values),
    ``bad_tag`` (command authentication failed), ``old_sequence`` (command replayed or out of order).
    """

    def __init__(self, message: str, raw: bytes = b"", reason: str = "malformed") -> None:
        super().__init__(message, raw)
        self.reason = reason


DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
"""No space left, a quota exceeded, a file past the size limit (RLIMIT_FSIZE): no room to write."""


def is_disk_full(exc: BaseException) -> bool:
    """True for an OSError that says the file system (or the file size limit) has no room left."""
    return isinstance(exc, OSError) and exc.errno in DISK_FULL_ERRNOS


class DiskFullError(RoverError, OSError):
    """A file could not be written for want of space: an environment fault, named with its path and the
    space left on that file system."""

    @classmethod
    def of(cls, exc: OSError, path: str | object) -> DiskFullError:
        """The error for ``exc`` raised writing ``path`` (its file system's free space measured now)."""
        import shutil
        from pathlib import Path

        where = Path(str(exc.filename or path))
        probe = next((p for p in (where, *where.parents) if p.exists()), Path("."))
        try:
            free = f"{shutil.disk_usage(probe).free:,} bytes free on its file system"
        except OSError:
            free = "free space unknown"
        error = cls(exc.errno, f"disk full: cannot write {where}: {exc.strerror or exc} ({free})")
        error.filename = str(where)
        return error

    def __str__(self) -> str:
        return str(self.strerror)
