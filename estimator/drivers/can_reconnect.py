"""A python-can bus that survives its adapter vanishing: losses are counted and the bus is reopened.

The USB-CAN adapter (or the emulated one on a pty) can disappear, for example when a cable is
replugged or the device reboots. ``ReconnectingBus`` catches the error on ``recv``/``send``,
closes the bus, and on later calls reopens it from the same configuration, with a growing pause
between attempts (the monotonic clock paces only these attempts, never data time).
``generation`` counts successful reopenings, so a caller can resend what a fresh device needs,
such as the AMU start command.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable

import can

from estimator.drivers.can_devices import CanBusConfig, open_can_bus
from estimator.errors import PortError

log = logging.getLogger(__name__)

LOST_ERRORS = (can.CanError, OSError, ValueError)
"""What python-can and pyserial raise when the adapter goes away (a closed port raises ValueError)."""


class ReconnectingBus:
    """recv/send of a python-can bus that reopens itself after the adapter vanished."""

    def __init__(self, cfg: CanBusConfig, *, backoff_s: tuple[float, float] = (0.05, 1.0),
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self.cfg = cfg
        self.backoff_s = backoff_s
        self._monotonic = monotonic
        self._bus: can.BusABC | None = open_can_bus(cfg)  # the first open must succeed
        self._delay_s = backoff_s[0]
        self._next_try = 0.0
        self.generation = 0
        self.stats = {"port_losses": 0, "reconnects": 0, "reconnect_failures": 0, "dropped_sends": 0}

    @property
    def connected(self) -> bool:
        """True while a bus is open."""
        return self._bus is not None

    @property
    def port(self) -> object | None:
        """The open bus's serial port (python-can slcan's ``serialPortOrig``); None without one."""
        return getattr(self._bus, "serialPortOrig", None)

    def _lost(self, exc: BaseException) -> None:
        log.warning("%s: CAN bus lost (%s); will reopen %s", self.cfg.name, exc, self.cfg.channel)
        self.stats["port_losses"] += 1
        self._close()
        self._delay_s = self.backoff_s[0]
        self._next_try = self._monotonic() + self._delay_s

    def _close(self) -> None:
        bus, self._bus = self._bus, None
        if bus is not None:
            with contextlib.suppress(*LOST_ERRORS):
                bus.shutdown()
            port = getattr(bus, "serialPortOrig", None)  # slcan's port, if shutdown failed to close it
            if port is not None:
                with contextlib.suppress(*LOST_ERRORS):
                    port.close()

    def _ensure(self) -> can.BusABC | None:
        """The open bus, reopening it when the pause has passed; None while it stays away."""
        if self._bus is not None or self._monotonic() < self._next_try:
            return self._bus
        try:
            self._bus = open_can_bus(self.cfg)
        except PortError:
            self.stats["reconnect_failures"] += 1
            self._delay_s = min(2 * self._delay_s, self.backoff_s[1])
            self._next_try = self._monotonic() + self._delay_s
            return None
        self.generation += 1
        self.stats["reconnects"] += 1
        log.info("%s: CAN bus reopened on %s", self.cfg.name, self.cfg.channel)
        return self._bus

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next message, or None (timeout, or the adapter is away)."""
        bus = self._ensure()
        if bus is None:
            if timeout:
                time.sleep(min(timeout, 0.05))
            return None
        try:
            return bus.recv(timeout=timeout)
        except LOST_ERRORS as exc:
            self._lost(exc)
            return None

    def send(self, msg: can.Message) -> None:
        """Send, or count the message as dropped while the adapter is away."""
        bus = self._ensure()
        if bus is None:
            self.stats["dropped_sends"] += 1
            return
        try:
            bus.send(msg)
        except LOST_ERRORS as exc:
            self.stats["dropped_sends"] += 1
            self._lost(exc)

    def shutdown(self) -> None:
        """Close the bus for good."""
        self._close()
        self._next_try = float("inf")
