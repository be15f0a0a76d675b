"""The downlink socket: UDP datagrams of telemetry, bound to loopback unless configured otherwise.

A reader thread drains the socket into a queue as datagrams arrive, so the kernel's receive buffer
does not overflow while the window is busy drawing; it wakes the window through a pipe (``fileno``)
that a Qt socket notifier watches. The queue is bounded in datagrams and in bytes (the oldest go,
counted); with ``allow_from`` (a host address: the rover's, when a key is set) a datagram from any
other host is refused unread and counted.
"""

from __future__ import annotations

import collections
import errno
import os
import socket
import threading
from collections.abc import Callable

from estimator.errors import PortError
from estimator.protocols.endpoints import parse_endpoint

DEFAULT_LISTEN = "127.0.0.1:10950"
"""Where the tool listens by default (the onboard program's default ``send_to``)."""
MAX_DATAGRAM = 65535
MAX_QUEUED = 200_000
"""Datagrams held for the window at most; beyond that the oldest are dropped and counted."""
MAX_QUEUED_BYTES = 32 << 20
"""Bytes held for the window at most (32 MiB: 50,000 of the largest packet); beyond, the oldest go."""


class Downlink:
    """A UDP socket read by its own thread; ``receive`` returns every datagram waiting (never blocks)."""

    def __init__(self, listen: str = DEFAULT_LISTEN, max_queued: int = MAX_QUEUED,
                 max_bytes: int = MAX_QUEUED_BYTES, allow_from: str | None = None) -> None:
        host, port = parse_endpoint(listen, "downlink address", bind=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            hint = ""
            if exc.errno == errno.EADDRINUSE:
                hint = ("; another tool (a second rover-gse?) listens there: give this one --listen "
                        "HOST:PORT and add that address to the onboard's [telemetry] send_to")
            raise PortError(f"downlink {listen}: cannot bind ({exc.strerror or exc}){hint}") from exc
        self.sock.settimeout(0.2)
        self.address = self.sock.getsockname()
        self._queue: collections.deque[bytes] = collections.deque()
        self.max_queued, self.max_bytes = max_queued, max_bytes
        self._lock = threading.Lock()
        self.queued_bytes = 0
        self.overflowed = 0
        """Datagrams dropped (the oldest) because the window fell ``max_queued`` or ``max_bytes`` behind."""
        self.overflowed_bytes = 0
        self.allow_from = allow_from
        self.refused_source = 0
        """Datagrams refused unread: they came from a host other than ``allow_from``."""
        self.last_refused_from = ""
        self.tap: Callable[[bytes], None] | None = None
        """Called by the reader thread with each datagram taken, as it comes (the session archive)."""
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="gse-downlink", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                data, source = self.sock.recvfrom(MAX_DATAGRAM)
            except TimeoutError:
                continue
            except OSError:
                return
            if self.allow_from is not None and source[0] != self.allow_from:
                self.refused_source += 1
                self.last_refused_from = f"{source[0]}:{source[1]}"
                continue
            if self.tap is not None:
                self.tap(data)
            if self._put(data):
                try:
                    os.write(self._wake_w, b"!")
                except OSError:
                    return

    def _put(self, data: bytes) -> bool:
        """Queue one datagram, dropping the oldest beyond either bound; True if the queue was empty."""
        with self._lock:
            was_empty = not self._queue
            self._queue.append(data)
            self.queued_bytes += len(data)
            while len(self._queue) > self.max_queued or self.queued_bytes > self.max_bytes:
                old = self._queue.popleft()
                self.queued_bytes -= len(old)
                self.overflowed += 1
                self.overflowed_bytes += len(old)
            return was_empty

    def fileno(self) -> int:
        """A descriptor that becomes readable when datagrams wait (for a Qt socket notifier)."""
        return self._wake_r

    def pending(self) -> int:
        """How many datagrams the reader thread holds for the window now."""
        return len(self._queue)

    def receive(self, limit: int = 10_000) -> list[bytes]:
        """The datagrams waiting now (at most ``limit``)."""
        try:
            while os.read(self._wake_r, 4096):
                pass
        except (BlockingIOError, OSError):
            pass
        out: list[bytes] = []
        with self._lock:
            while self._queue and len(out) < limit:
                out.append(self._queue.popleft())
                self.queued_bytes -= len(out[-1])
        if self._queue:                          # more than the limit: wake the window again
            os.write(self._wake_w, b"!")
        return out

    def close(self) -> None:
        """Stop the thread and close the socket and the pipe (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join()
        self.sock.close()
        for fd in (self._wake_r, self._wake_w):
            os.close(fd)
