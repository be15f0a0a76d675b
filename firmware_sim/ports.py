"""Virtual ports for the emulators: pty pairs with stable symlinks (pty_port.py), and a TCP server of
several clients.

Port-level faults act here as the real link fails: a TCP server resets each connection (RST) and keeps
listening (``reset_clients``), or stops listening while its device boots (``set_listening``); a pty
vanishes and returns under its name (``PtyPort.set_plugged``).

The buffered, non-blocking I/O both share (outbox, waker, tap, session protocol): port_io.py.
"""

from __future__ import annotations

import contextlib
import logging
import selectors
import socket
import struct
import threading
from collections.abc import Callable

from estimator.errors import PortError
from firmware_sim.port_io import (
    POLL_S,
    READ_CHUNK,
    Outbox,
    SessionFactory,
    Tap,
    Waker,
    halt_thread,
    safe_feed,
    tap_bytes,
)
from firmware_sim.pty_port import PtyPort

__all__ = ["MAX_TCP_CLIENTS", "PtyPort", "TcpServer"]

ResetDone = Callable[[int], None]
"""Called from the serving thread with the number of connections a reset closed."""

log = logging.getLogger(__name__)

MAX_TCP_CLIENTS = 4
"""Connections one TCP endpoint serves at once; a further one is closed at once (see TcpServer)."""


class _Client:
    """One TCP connection: its socket, its own bounded outbox and its own device session."""

    def __init__(self, sock: socket.socket, connect: SessionFactory, wake: Callable[[], None],
                 on_sent: Callable[[bytes], None]) -> None:
        self.sock = sock
        self.outbox = Outbox(wake, on_sent=on_sent)
        self.outbox.direct = sock.send
        self.session = connect(self.outbox.put)

    def close(self) -> None:
        self.session.close()
        with contextlib.suppress(OSError):
            self.sock.close()


class TcpServer:
    """A TCP endpoint on the loopback serving up to ``max_clients`` connections at once, independently.

    The rule followed (Hokuyo's Ethernet sensors; the UXM-30LX-EW manual is not public here): the
    measuring unit is one (laser, motor and timestamp counter are shared, so a QT from one client
    darkens the laser for all), while each connection has its own command stream, its own replies
    and its own MD/GD requests. One thread serves every connection without blocking: a client that
    stays idle, or streams without reading, only fills its own bounded outbox (oldest bytes dropped,
    as a full send buffer would) and never holds up another. A connection beyond ``max_clients`` is
    accepted and closed at once, so the client sees a clean refusal instead of a silent hang.
    """

    def __init__(self, connect: SessionFactory, host: str = "127.0.0.1", port: int = 10940,
                 name: str = "tcp", max_clients: int = MAX_TCP_CLIENTS) -> None:
        self.host = host
        self._port = port
        self.name = name
        self._connect = connect
        self.max_clients = max_clients
        self._waker = Waker()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lsock: socket.socket | None = None
        self._clients: dict[int, _Client] = {}
        self.clients_served = 0
        self.tap: Tap | None = None
        self.clients_refused = 0
        self.clients_reset = 0
        """Connections closed with RST by a fault (reset_clients)."""
        self._resets: list[ResetDone | None] = []
        self._resets_lock = threading.Lock()
        self._want_listening = True

    @property
    def port(self) -> int:
        """The port actually bound (useful with port 0; the same while it does not listen)."""
        return self._port

    @property
    def url(self) -> str:
        """pyserial-style URL of the endpoint."""
        return f"socket://{self.host}:{self.port}"

    def start(self) -> TcpServer:
        """Bind, listen and start serving."""
        self._lsock = self._listen()
        self._port = self._lsock.getsockname()[1]  # a later listen (after a boot) takes the same port
        self._thread = threading.Thread(target=self._run, name=f"firmware_sim-tcp-{self.name}", daemon=True)
        self._thread.start()
        return self

    def _listen(self) -> socket.socket:
        lsock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            lsock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            lsock.bind((self.host, self._port))
            lsock.listen(8)
            lsock.setblocking(False)
        except OSError as exc:
            lsock.close()
            raise PortError(f"cannot listen on {self.host}:{self._port}: {exc}") from exc
        return lsock

    def reset_clients(self, done: ResetDone | None = None) -> None:
        """Reset every connection with RST (SO_LINGER 0, then close), as a device whose TCP stack drops
        its connections; the server keeps listening. Done by the serving thread at once; ``done`` gets
        the number of connections closed."""
        with self._resets_lock:
            self._resets.append(done)
        self._waker.wake()

    def set_listening(self, on: bool) -> None:
        """Stop listening (a host's connect is refused, as while the device boots) or listen again on the
        same port; the serving thread does it at once."""
        if on != self._want_listening:
            self._want_listening = on
            self._waker.wake()

    def _apply_requests(self, sel: selectors.BaseSelector) -> None:
        with self._resets_lock:
            resets, self._resets = self._resets, []
        if not self._want_listening and self._lsock is not None:  # stop listening before the resets
            self._toggle_listening(sel)
        for done in resets:
            n = len(self._clients)
            for client in list(self._clients.values()):
                self._reset(sel, client)
            self.clients_reset += n
            if done is not None:
                done(n)
        if self._want_listening != (self._lsock is not None):
            self._toggle_listening(sel)

    def _reset(self, sel: selectors.BaseSelector, client: _Client) -> None:
        with contextlib.suppress(OSError):
            client.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        self._drop(sel, client)

    def _toggle_listening(self, sel: selectors.BaseSelector) -> None:
        lsock = self._lsock
        if lsock is not None:
            with contextlib.suppress(KeyError, ValueError):
                sel.unregister(lsock)
            self._lsock = None
            lsock.close()
            return
        try:
            self._lsock = self._listen()
        except PortError as exc:  # taken meanwhile: tried again at the next poll
            log.warning("%s: %s", self.name, exc)
            self._stop.wait(POLL_S)
            return
        sel.register(self._lsock, selectors.EVENT_READ)

    def _run(self) -> None:
        assert self._lsock is not None
        sel = selectors.DefaultSelector()
        sel.register(self._waker.r, selectors.EVENT_READ)
        sel.register(self._lsock, selectors.EVENT_READ)
        try:
            while not self._stop.is_set():
                self._apply_requests(sel)
                for client in list(self._clients.values()):
                    want = selectors.EVENT_READ | (selectors.EVENT_WRITE if client.outbox.pending() else 0)
                    sel.modify(client.sock, want, client)
                for key, mask in sel.select(POLL_S):
                    if key.fd == self._waker.r:
                        self._waker.drain()
                    elif key.fileobj is self._lsock:
                        self._accept(sel)
                    elif not self._service(key.data, mask):
                        self._drop(sel, key.data)
        finally:
            for client in list(self._clients.values()):
                self._drop(sel, client)
            sel.close()

    def _accept(self, sel: selectors.BaseSelector) -> None:
        assert self._lsock is not None
        try:
            sock, _ = self._lsock.accept()
        except (BlockingIOError, InterruptedError):
            return
        if len(self._clients) >= self.max_clients:
            self.clients_refused += 1
            log.warning("%s: connection refused, %d clients already", self.name, len(self._clients))
            sock.close()
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        client = _Client(sock, self._connect, self._waker.wake,
                         lambda data: tap_bytes(self.tap, self.name, "from_device", data))
        self._clients[sock.fileno()] = client
        sel.register(sock, selectors.EVENT_READ, client)
        self.clients_served += 1

    def _service(self, client: _Client, mask: int) -> bool:
        """Read and write what the connection allows now; False when it has gone."""
        if mask & selectors.EVENT_READ:
            try:
                data = client.sock.recv(READ_CHUNK)
            except (BlockingIOError, InterruptedError):
                data = None
            except OSError:
                return False
            if data == b"":
                return False
            if data:
                tap_bytes(self.tap, self.name, "to_device", data)
                safe_feed(client.session, data, self.name)
        if mask & selectors.EVENT_WRITE:
            try:
                client.outbox.send_with(client.sock.send)
            except OSError:
                return False
        return True

    def _drop(self, sel: selectors.BaseSelector, client: _Client) -> None:
        with contextlib.suppress(KeyError, ValueError, OSError):
            sel.unregister(client.sock)
        self._clients = {fd: c for fd, c in self._clients.items() if c is not client}
        client.close()

    def stop(self) -> None:
        """Stop serving, close the clients and the listening socket."""
        halt_thread(self)
        if self._lsock is not None:
            self._lsock.close()
            self._lsock = None
        self._waker.close()
