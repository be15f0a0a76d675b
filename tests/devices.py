"""Stand-ins on real loopback ports: the in-process emulated LRF, a bare SCIP client over TCP, and a
ground tool that collects every UDP datagram sent to it."""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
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


@dataclass
class UdpListener:
    """A UDP socket on a free loopback port and the datagrams received on it so far."""

    sock: socket.socket
    address: str
    """Its 'host:port'."""
    datagrams: list[bytes] = field(default_factory=list)


@contextmanager
def udp_listener() -> Iterator[UdpListener]:
    """A ground tool stand-in: a thread collects every datagram until the with-block ends."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.1)
    listener = UdpListener(sock, f"127.0.0.1:{sock.getsockname()[1]}")
    stop = threading.Event()

    def collect() -> None:
        while not stop.is_set():
            try:
                listener.datagrams.append(listener.sock.recv(65536))
            except TimeoutError:
                continue

    thread = threading.Thread(target=collect, name="udp-listener")
    thread.start()
    try:
        yield listener
    finally:
        stop.set()
        thread.join()
        listener.sock.close()
