"""The control port of ``rover-bench devices``: a line-based TCP server on the loopback.

Each line a client sends is one command (``fault {...}``, ``faults``, ``time``, ``origin``, ``help``;
scenarios/cli/devices_faults.py) answered by one line. Several clients may be connected at once, each
served by its own thread; a line longer than ``MAX_LINE`` bytes is answered with an error and the
connection closed.
"""

from __future__ import annotations

import contextlib
import logging
import socket
import socketserver
import threading
from collections.abc import Callable

from estimator.errors import PortError

log = logging.getLogger(__name__)

MAX_LINE = 4096
"""The longest command line taken (bytes, its LF included)."""

Handler = Callable[[str], "str | None"]


class _Connection(socketserver.StreamRequestHandler):
    server: _Server

    def setup(self) -> None:
        super().setup()
        self.server.track(self.request, True)

    def finish(self) -> None:
        self.server.track(self.request, False)
        with contextlib.suppress(OSError):
            super().finish()

    def handle(self) -> None:
        while True:
            raw = self.rfile.readline(MAX_LINE + 1)
            if not raw:
                return
            if len(raw) > MAX_LINE and not raw.endswith(b"\n"):
                self.wfile.write(f"error: line longer than {MAX_LINE} bytes\n".encode())
                return
            try:
                answer = self.server.answer(raw.decode("utf-8", errors="replace"))
            except Exception as exc:  # a bug answers an error, never kills the port
                log.exception("control: command %r failed", raw[:64])
                answer = f"error: {type(exc).__name__}: {exc}"
            if answer is not None:
                self.wfile.write((answer.replace("\n", " ") + "\n").encode())


class _Server(socketserver.ThreadingTCPServer):
    allow_reuse_address = True
    daemon_threads = True
    block_on_close = False

    def __init__(self, address: tuple[str, int], handle: Handler) -> None:
        self.answer = handle
        self._open: set[socket.socket] = set()
        self._lock = threading.Lock()
        super().__init__(address, _Connection)

    def track(self, sock: socket.socket, on: bool) -> None:
        with self._lock:
            (self._open.add if on else self._open.discard)(sock)

    def close_connections(self) -> None:
        with self._lock:
            for sock in self._open:
                with contextlib.suppress(OSError):
                    sock.shutdown(socket.SHUT_RDWR)


class ControlServer:
    """The devices command's control port: ``handle`` answers each line."""

    def __init__(self, handle: Handler, host: str = "127.0.0.1", port: int = 0) -> None:
        try:
            self._server = _Server((host, port), handle)
        except OSError as exc:
            raise PortError(f"cannot listen on {host}:{port}: {exc}") from exc
        self._thread: threading.Thread | None = None

    @property
    def endpoint(self) -> str:
        """``HOST:PORT`` of the control port."""
        host, port = self._server.server_address[:2]
        return f"{host!s}:{port}"

    def start(self) -> ControlServer:
        """Serve on a thread of its own."""
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.2},
                                        name="rover-bench-control", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving, end the connections, close the port (idempotent)."""
        if self._thread is not None:
            self._server.shutdown()
            self._thread.join()
            self._thread = None
        self._server.close_connections()
        self._server.server_close()
