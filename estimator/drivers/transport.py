"""Byte ports chosen by URL (pyserial's ``serial_for_url``): a pty/tty path, ``socket://host:port``, ``loop://``."""

from __future__ import annotations

import contextlib
import math
from typing import Protocol, runtime_checkable

import serial

from estimator.errors import ConfigError, PortError


@runtime_checkable
class SerialPort(Protocol):
    """What the drivers use of an open port (every pyserial port class and the project's URL handlers)."""

    timeout: float | None

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes (fewer at the read timeout)."""
        ...

    def write(self, data: bytes, /) -> int | None:
        """Send ``data``."""
        ...

    def reset_input_buffer(self) -> None:
        """Drop what waits to be read."""
        ...

    def close(self) -> None:
        """Close the port."""
        ...


def open_port(url: str, *, timeout_s: float, baudrate: int = 115200, name: str = "port") -> SerialPort:
    """An open pyserial port for ``url`` (read timeout ``timeout_s``); PortError names device and URL."""
    if not isinstance(url, str) or not url:
        raise ConfigError(f"{name}: url={url!r}: must be a non-empty string (path, socket://, loop://)")
    if not (isinstance(timeout_s, int | float) and math.isfinite(timeout_s) and timeout_s >= 0):
        raise ConfigError(f"{name}: timeout_s={timeout_s!r}: must be a finite number >= 0")
    if not isinstance(baudrate, int) or baudrate <= 0:
        raise ConfigError(f"{name}: baudrate={baudrate!r}: must be an int > 0")
    try:
        port = serial.serial_for_url(url, baudrate=baudrate, timeout=timeout_s, write_timeout=1.0)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise PortError(f"{name}: cannot open {url!r}: {exc}") from exc
    if not isinstance(port, SerialPort):  # pyserial's SerialBase leaves reset_input_buffer to its ports
        close_quietly(port)
        raise PortError(f"{name}: {url!r} opens a {type(port).__name__}, which cannot reset its input")
    return port


def close_quietly(port: SerialPort | serial.SerialBase | None) -> None:
    """Close a port, ignoring the errors of a port that already vanished."""
    if port is None:
        return
    with contextlib.suppress(serial.SerialException, OSError):
        port.close()


def buffered_channel(channel: str) -> str:
    """The ``buffered://`` URL of a plain device path (estimator/drivers/protocol_buffered.py); a URL
    (``socket://``, ``loop://``...) or an empty channel is returned as it is."""
    if not channel or "://" in channel:
        return channel
    if "estimator.drivers" not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append("estimator.drivers")
    return f"buffered://{channel}"
