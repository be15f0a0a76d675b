"""The downlink socket: UDP datagrams of telemetry, bound to loopback unless configured otherwise."""

from __future__ import annotations

import socket

from estimator.errors import ConfigError, PortError

DEFAULT_LISTEN = "127.0.0.1:10950"
"""Where the tool listens by default (the onboard program's default ``send_to``)."""
MAX_DATAGRAM = 65535


def parse_endpoint(text: str, what: str) -> tuple[str, int]:
    """('host', port) from 'host:port'; ConfigError naming what was wrong."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise ConfigError(f"{what} {text!r}: allowed 'host:port' with a port in 0..65535")
    return host, int(port)


class Downlink:
    """A non-blocking UDP socket; ``receive`` returns every datagram waiting (never blocks)."""

    def __init__(self, listen: str = DEFAULT_LISTEN) -> None:
        host, port = parse_endpoint(listen, "downlink address")
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise PortError(f"downlink {listen}: cannot bind ({exc.strerror or exc})") from exc
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()

    def fileno(self) -> int:
        """The socket's descriptor (for a Qt socket notifier)."""
        return self.sock.fileno()

    def receive(self, limit: int = 10_000) -> list[bytes]:
        """The datagrams waiting now (at most ``limit``)."""
        out = []
        while len(out) < limit:
            try:
                data, _ = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            out.append(data)
        return out

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
