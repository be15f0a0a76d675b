"""The internet sockets a process holds, read from /proc as ``ss -p`` does: each ``socket:[inode]`` among
its file descriptors, found in /proc/PID/net/{tcp,tcp6,udp,udp6} with its local address and state."""

from __future__ import annotations

import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

TCP_LISTEN = "0A"


@dataclass(frozen=True)
class InetSocket:
    """One TCP or UDP socket: its protocol, local address and port, and TCP state (hex, as /proc has it)."""

    pid: int
    proto: str
    host: str
    port: int
    state: str

    @property
    def loopback(self) -> bool:
        """True when its local address is a loopback address."""
        return ipaddress.ip_address(self.host).is_loopback

    def __str__(self) -> str:
        return f"pid {self.pid} {self.proto} {self.host}:{self.port} state {self.state}"


def _address(text: str) -> tuple[str, int]:
    hexhost, hexport = text.split(":")
    raw = bytes.fromhex(hexhost)
    if len(raw) == 4:
        host = str(ipaddress.IPv4Address(raw[::-1]))
    else:  # four 32-bit words, each in host (little-endian) order
        host = str(ipaddress.IPv6Address(b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))))
    return host, int(hexport, 16)


def _inodes(pid: int) -> set[str]:
    out = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            out.add(target[8:-1])
    return out


def inet_sockets(pid: int) -> list[InetSocket]:
    """The TCP and UDP sockets process ``pid`` holds (an unbound UDP socket is not listed: it has no port)."""
    inodes = _inodes(pid)
    found = []
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        table = Path(f"/proc/{pid}/net/{proto}")
        if not table.exists():
            continue
        for line in table.read_text().splitlines()[1:]:
            cols = line.split()
            if cols[9] in inodes:
                host, port = _address(cols[1])
                found.append(InetSocket(pid, proto, host, port, cols[3]))
    return found


def children(pid: int) -> list[int]:
    """The pids of every descendant of ``pid`` (its children, theirs...)."""
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            out += kids
            todo += kids
    return out


def exposed(pids: list[int]) -> list[InetSocket]:
    """Sockets of these processes bound to a non-loopback address (0.0.0.0 or an interface's)."""
    return [s for pid in pids for s in inet_sockets(pid) if not s.loopback]
