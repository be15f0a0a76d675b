"""The AMU's serial text output (one line per sample, AMU-1802 style) over a port chosen by URL.

Start and stop: the host writes the SLCAN-formed command frame ``t0502`` + data + CR, as the public
AMU-1802 driver does on open (``t05020707``: float text output); ``t05020000`` stops the output.
Device time: the text line carries no time. Each sample is stamped like the AMU's CAN frames: the
bus device time of the latest motor status (``BusClock``), plus the AMU's 20 ms period for each
further sample before the next status. Lines without ten numeric fields are counted and dropped.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from estimator.drivers.can_assembly import BusClock
from estimator.drivers.transport import SerialPort, close_quietly, open_port
from estimator.errors import DeviceError, DeviceTimeout
from estimator.protocols.amu import TEXT_MODE_COMMAND, AmuTextDeframer, AmuTextSample, attitude_sample
from estimator.protocols.samples import AttitudeSample

log = logging.getLogger(__name__)

STOP_COMMAND = b"t05020000\r"
PERIOD_S = 0.02
FIRST_LINE_S = 1.0
"""How long ``open`` waits for the first valid text line after the start command."""


@dataclass
class AmuSerialStats:
    """Counters of the text driver (only grow)."""

    samples: int = 0
    bad_lines: int = 0
    port_losses: int = 0


class AmuSerialDriver:
    """``open`` (start command, first line awaited), then ``poll`` for AttitudeSamples in bus device time."""

    def __init__(self, url: str, clock: BusClock, *, name: str = "attitude", baudrate: int = 38400,
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self.url, self.name, self.baudrate = url, name, baudrate
        self.clock = clock
        self._monotonic = monotonic
        self.port: SerialPort | None = None
        self._deframer = AmuTextDeframer()
        self.stats = AmuSerialStats()
        self._generation = -1
        self._since_status = 0
        self._pending: list[AmuTextSample] = []

    def open(self, first_line_s: float = FIRST_LINE_S) -> None:
        """Open the port, start the output and wait for one valid line; DeviceTimeout/DeviceError else."""
        self.port = open_port(self.url, timeout_s=0.02, baudrate=self.baudrate, name=self.name)
        seen = bytearray()
        try:
            self.port.reset_input_buffer()
            self.port.write(TEXT_MODE_COMMAND)
            deadline = self._monotonic() + first_line_s
            while self._monotonic() < deadline and not self._pending:
                chunk = self.port.read(4096)
                if len(seen) < 64:
                    seen += chunk[:64 - len(seen)]
                self._pending += self._deframer.feed(chunk)
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise DeviceError(f"{self.name}: port {self.url} failed while starting the AMU: {exc}") from exc
        if not self._pending:
            self.close()
            if not seen:
                raise DeviceTimeout(f"{self.name}: {self.url}: no AMU text line within {first_line_s:g} s "
                                    "of the start command (the port stayed silent)")
            raise DeviceError(f"{self.name}: {self.url}: bytes but no AMU text line within "
                              f"{first_line_s:g} s "
                              f"(wrong protocol or baud rate? first bytes {bytes(seen)!r})", raw=bytes(seen))

    def poll(self) -> list[AttitudeSample]:
        """Samples of the lines received since the last call."""
        if self.port is None:
            return []
        texts, self._pending = self._pending, []
        try:
            texts += self._deframer.feed(self.port.read(65536))
        except (serial.SerialException, OSError) as exc:
            self.stats.port_losses += 1
            log.warning("%s: port %s lost: %s", self.name, self.url, exc)
            self.close()
            return []
        self.stats.bad_lines = self._deframer.stats.bad_frames
        out = [attitude_sample(t.angles(), self._stamp(), t.rates()) for t in texts]
        self.stats.samples += len(out)
        return out

    def _stamp(self) -> float:
        if self.clock.generation != self._generation:
            self._generation, self._since_status = self.clock.generation, 0
        base = self.clock.latest_s if self.clock.latest_s is not None else 0.0
        t_s = base + PERIOD_S * self._since_status
        self._since_status += 1
        return round(t_s, 6)

    def close(self) -> None:
        """Stop the output and close the port (idempotent)."""
        if self.port is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self.port.write(STOP_COMMAND)
        close_quietly(self.port)
        self.port = None
