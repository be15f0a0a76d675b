"""The project's one error tree."""

from __future__ import annotations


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
