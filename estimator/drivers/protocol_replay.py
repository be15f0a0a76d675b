"""``replay://<port>``: a pyserial port playing back recorded device traffic (``rover-onboard --replay``).

pyserial finds this module by its name (``protocol_replay`` in a package listed in
``serial.protocol_handler_packages``; ``install`` adds it). The bytes come from one ReplaySource
shared by every replay port: the recorded from-device chunks of all ports in capture order. A read
on one port releases the chunks up to that port's next one, so no port sees data before every
other port's earlier data is available, as on the bench. Writes are accepted and counted (the
recorded run already holds the device's answers). A read never waits: an empty read is a timeout.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import serial
from serial.serialutil import PortNotOpenError, SerialBase, SerialException

if TYPE_CHECKING:
    from typing_extensions import Buffer  # collections.abc.Buffer from Python 3.12 on

_SOURCE: ReplaySource | None = None
_LOCK = threading.Lock()


class ReplaySource:
    """The recorded from-device chunks of every port, released in order; ``on_end`` when all are read."""

    def __init__(self, chunks: Sequence[tuple[str, bytes]], on_end: Callable[[], None] | None = None) -> None:
        self._chunks = deque(chunks)
        self.ports = {name for name, _ in chunks}
        self.buffers: dict[str, bytearray] = {name: bytearray() for name in self.ports}
        self.written: dict[str, int] = dict.fromkeys(self.ports, 0)
        self._on_end = on_end
        self.ended = False

    def available(self, port: str) -> int:
        """Bytes readable on ``port`` now (releasing chunks up to its next one if it has none)."""
        with _LOCK:
            buf = self.buffers.setdefault(port, bytearray())
            while not buf and self._chunks:
                name, data = self._chunks.popleft()
                self.buffers.setdefault(name, bytearray()).extend(data)
            if not self._chunks and not any(self.buffers.values()) and not self.ended:
                self.ended = True
                if self._on_end is not None:
                    self._on_end()
            return len(buf)

    def take(self, port: str, size: int) -> bytes:
        """Up to ``size`` bytes of ``port``."""
        self.available(port)
        with _LOCK:
            buf = self.buffers[port]
            out = bytes(buf[:size])
            del buf[:size]
            return out


def install(source: ReplaySource) -> None:
    """Make ``replay://`` URLs play ``source``."""
    global _SOURCE
    _SOURCE = source
    if "estimator.drivers" not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append("estimator.drivers")


class Serial(SerialBase):
    """The replay port (pyserial SerialBase)."""

    def open(self) -> None:
        """Open ``replay://<port>`` (the port name must be in the installed source)."""
        if self.port is None:
            raise SerialException("replay: no port given")
        name = str(self.port).removeprefix("replay://").strip("/")
        if _SOURCE is None:
            raise SerialException(f"replay://{name}: no recording loaded")
        self.name_in_recording = name
        self.is_open = True

    def close(self) -> None:
        """Close (the source keeps its position, as a device keeps its stream)."""
        self.is_open = False

    def _reconfigure_port(self, *args: object, **kwargs: object) -> None:
        """Nothing to configure."""

    @property
    def in_waiting(self) -> int:
        """Bytes readable now."""
        if not self.is_open or _SOURCE is None:
            raise PortNotOpenError()
        return _SOURCE.available(self.name_in_recording)

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` recorded bytes; b'' (a timeout) when this port has none left."""
        if not self.is_open or _SOURCE is None:
            raise PortNotOpenError()
        return _SOURCE.take(self.name_in_recording, size)

    def write(self, data: Buffer, /) -> int:
        """Accepted and counted, not played anywhere."""
        if not self.is_open or _SOURCE is None:
            raise PortNotOpenError()
        n = memoryview(data).nbytes
        _SOURCE.written[self.name_in_recording] = _SOURCE.written.get(self.name_in_recording, 0) + n
        return n

    def reset_input_buffer(self) -> None:
        """Nothing is discarded: the recorded stream is the device's."""

    def reset_output_buffer(self) -> None:
        """Nothing to discard."""

    def flush(self) -> None:
        """Nothing to flush."""

    @property
    def out_waiting(self) -> int:
        """Nothing waits to go out."""
        return 0

    def _update_rts_state(self) -> None:
        pass

    def _update_dtr_state(self) -> None:
        pass
