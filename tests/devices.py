"""In-process emulated LRF on real ports for the device tests, and a bare SCIP client over TCP."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from firmware_sim.pacer import Pacer
from firmware_sim.ports import PtyPort, TcpServer
from firmware_sim.scip.sensor import ScipSensor


@contextmanager
def served_lrf(sensor: ScipSensor, clock, pty_dir: Path | None = None
               ) -> Iterator[tuple[TcpServer, PtyPort | None]]:
    """The sensor on TCP (a free port) and, given pty_dir, on a pty there, paced by clock; stopped after."""
    server = TcpServer(sensor.tcp_factory(), port=0).start()
    pty = PtyPort(pty_dir, "lrf", sensor.connect).start() if pty_dir is not None else None
    pacer = Pacer(sensor.tick, clock).start()
    try:
        yield server, pty
    finally:
        pacer.stop()
        server.stop()
        if pty is not None:
            pty.stop()


def scip_reply(sock: socket.socket, command: bytes) -> bytes:
    """Send one SCIP command on a connected socket and read its reply up to the closing LF LF."""
    sock.sendall(command)
    data = b""
    while not data.endswith(b"\n\n"):
        chunk = sock.recv(65536)
        assert chunk, data
        data += chunk
    return data
