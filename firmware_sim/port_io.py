"""The I/O the emulators' ports share: the session a device offers, a bounded outbox, a self-pipe waker.

A port (ports.py) reads and writes without blocking from one thread; a device's writes go out
through an ``Outbox`` and a ``Waker`` interrupts the port's select() when they arrive. A tap (a
recorder) and a device session may fail: ``tap_bytes`` and ``safe_feed`` log it and the port goes on.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
from collections.abc import Callable
from typing import Any, Protocol

log = logging.getLogger("firmware_sim.ports")  # the ports' own logger: their messages keep one name


OUTBOX_BYTES = 1 << 20
"""What a port holds for a peer that does not read, beyond the kernel's own buffer (whole messages)."""
POLL_S = 0.2
"""How often a port thread looks at its stop flag when nothing happens (wake-ups are immediate)."""
READ_CHUNK = 4096


class Session(Protocol):
    """What a device offers one connection: bytes in, and a close when the peer goes away."""

    def feed(self, data: bytes) -> None:
        """Bytes from the host."""

    def close(self) -> None:
        """The connection ended."""


Write = Callable[[bytes], Any]
"""A connection's write function: one message of the device (a port's says False when it dropped it
whole; a device that does not count its losses ignores the answer)."""
SessionFactory = Callable[[Write], Session]
"""Called with the connection's write function; returns the session that serves it."""
Tap = Callable[[str, str, bytes], None]
"""Called with (port name, "from_device" or "to_device", bytes) for every chunk that crossed a port."""


class Outbox:
    """Bytes waiting to go out on one connection; bounded in whole messages.

    Each ``put`` is one message of the device (a SCIP reply, an SLCAN line). One that does not fit
    in what is left of ``limit_bytes`` is dropped whole, as a device's full transmit FIFO loses the
    newest frame: the peer never sees a torn message, and what waits is never more than the limit.

    With ``direct`` (a non-blocking send), ``put`` hands the bytes straight to the port when nothing
    waits before them: the device's writes leave from the thread that made them (the stepping
    thread for scans and frames) without a hop through the port thread. What the port does not take
    waits here for the port thread. ``on_sent`` sees every byte that left, in order.
    """

    def __init__(self, wake: Callable[[], None], limit_bytes: int = 1 << 20,
                 on_sent: Callable[[bytes], None] | None = None) -> None:
        self._lock = threading.Lock()
        self._buf = bytearray()
        self._wake = wake
        self._limit = limit_bytes
        self._on_sent = on_sent
        self.direct: Callable[[bytes], int] | None = None
        self.dropped_bytes = 0
        self.dropped_messages = 0

    def _sent(self, data: bytes) -> None:
        if data and self._on_sent is not None:
            self._on_sent(data)

    def put(self, data: bytes) -> bool:
        """Send at once what the port takes (``direct``), queue the rest and wake the port thread.

        False when the message was dropped whole (no room left within the limit), else True.
        """
        if not data:
            return True
        with self._lock:
            if not self._buf and self.direct is not None:
                try:
                    n = self.direct(data)
                except OSError:  # full (BlockingIOError) or gone: the port thread deals with it
                    n = 0
                self._sent(data[:n])
                data = data[n:]
                if not data:
                    return True
            was_empty = not self._buf
            if len(self._buf) + len(data) > self._limit:
                self.dropped_bytes += len(data)
                self.dropped_messages += 1
                return False
            self._buf += data
        if was_empty:  # a non-empty outbox is already watched for writability: one wake-up per burst
            self._wake()
        return True

    def retarget(self, limit_bytes: int, direct: Callable[[bytes], int] | None, clear: bool = False) -> None:
        """A new bound and direct send (a host came or went); ``clear`` forgets what waits."""
        with self._lock:
            self._limit, self.direct = limit_bytes, direct
            if clear:
                self._buf.clear()
        self._wake()

    def pending(self) -> bool:
        """True when bytes wait."""
        with self._lock:
            return bool(self._buf)

    def send_with(self, send: Callable[[bytes], int]) -> bytes:
        """Hand as much as the peer takes to ``send`` (non-blocking); returns the bytes it took."""
        with self._lock:
            if not self._buf:
                return b""
            try:
                n = send(bytes(self._buf[:65536]))
            except BlockingIOError:
                return b""
            sent = bytes(self._buf[:n])
            del self._buf[:n]
            self._sent(sent)
            return sent


class Waker:
    """A self-pipe that interrupts a select() at once."""

    def __init__(self) -> None:
        self.r, self.w = os.pipe()
        os.set_blocking(self.r, False)
        os.set_blocking(self.w, False)

    def wake(self) -> None:
        """Make the pipe readable."""
        with contextlib.suppress(BlockingIOError, OSError):
            os.write(self.w, b"x")

    def drain(self) -> None:
        """Empty the pipe."""
        with contextlib.suppress(BlockingIOError, OSError):
            while os.read(self.r, 4096):
                pass

    def close(self) -> None:
        """Close both ends."""
        for fd in (self.r, self.w):
            with contextlib.suppress(OSError):
                os.close(fd)


def tap_bytes(tap: Tap | None, name: str, direction: str, data: bytes) -> None:
    """Show bytes that crossed a port to the tap (a recorder); its failure never kills the port."""
    if tap is None or not data:
        return
    try:
        tap(name, direction, data)
    except Exception:
        log.exception("%s: tap failed", name)


def safe_feed(session: Session, data: bytes, name: str) -> None:
    """Give bytes to a session; a device bug is logged, never kills the port."""
    try:
        session.feed(data)
    except Exception:
        log.exception("%s: session failed on %r", name, data[:64])


class ServedPort(Protocol):
    """A port with a serving thread: its stop event, its waker and the thread (None once joined)."""

    _stop: threading.Event
    _waker: Waker
    _thread: threading.Thread | None


def halt_thread(port: ServedPort) -> None:
    """Ask a port's serving thread to stop (its ``_stop`` event), wake it, and wait for it."""
    port._stop.set()
    port._waker.wake()
    if port._thread is not None:
        port._thread.join()
        port._thread = None
