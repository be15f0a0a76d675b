"""pyserial URL handler ``buffered://PATH``: a serial port that reads what is waiting in one system call.

python-can's ``slcan`` client reads its adapter one byte at a time (``read(1)`` in a loop over
``in_waiting``), and pyserial's posix ``read`` costs a ``select`` and a ``read`` system call per
call: two system calls per byte, about 16,000 a second for one adapter's 400 frames. This port
(pyserial's own extension point, like its ``spy://``) fills a buffer with everything that is
waiting and serves ``read`` from it; the bytes, their order and the timeouts are unchanged. It also
picks the adapter's status replies (``F``) out of what it reads (``status_replies``,
estimator/drivers/slcan_status.py), which python-can's client has no reader for.
The onboard opens an slcan channel that is a plain device path through it
(``estimator.drivers.transport.buffered_channel``); python-can itself is not changed.
"""

from __future__ import annotations

from typing import Any

import serial

from estimator.drivers.slcan_status import StatusReplies

_PORT: property = serial.SerialBase.__dict__["port"]
"""pyserial's ``port`` property (its setter closes, renames and reopens an open port)."""


class Serial(serial.Serial):
    """The native serial port with a read buffer (``buffered://`` + the device path)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:  # pyserial's own arguments, passed on
        self._rbuf = bytearray()
        self.status_replies = StatusReplies()
        """The adapter's ``F`` replies among the bytes read (the onboard asks for them)."""
        super().__init__(*args, **kwargs)

    @property
    def port(self) -> str | None:
        """The device path."""
        return super().port

    @port.setter
    def port(self, value: str | None) -> None:
        if value is not None:
            _PORT.__set__(self, self.from_url(value))

    @staticmethod
    def from_url(url: str) -> str:
        """The device path of a ``buffered://PATH`` URL."""
        if not url.startswith("buffered://"):
            raise serial.SerialException(f"expected buffered://PATH, got {url!r}")
        return url.removeprefix("buffered://")

    @property
    def in_waiting(self) -> int:
        """Bytes buffered here plus those waiting in the system."""
        return len(self._rbuf) + super().in_waiting

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes: from the buffer, refilled with all that waits (or blocking as pyserial)."""
        if len(self._rbuf) < size:
            waiting = super().in_waiting
            need = size - len(self._rbuf)
            chunk = super().read(max(waiting, need) if waiting else need)
            self.status_replies.feed(chunk)
            self._rbuf += chunk
        out = bytes(self._rbuf[:size])
        del self._rbuf[:size]
        return out

    def reset_input_buffer(self) -> None:
        """Drop the buffered bytes and the system's."""
        self._rbuf.clear()
        super().reset_input_buffer()
