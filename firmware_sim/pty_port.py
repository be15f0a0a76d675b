"""A pty pair as a device's serial port: the device on the master, the slave linked under a stable name.

With ``absent_bytes`` the port tracks whether a host has the slave open (the master reads EIO without
one; packet mode shows a host flushing its input, as pyserial does when it opens the port).

``set_plugged(False)`` unplugs the device as a USB cable pulled out: the master is closed (a host's open
fd is hung up: its reads end, its writes fail with EIO), the link is removed and the device's session
ends; ``set_plugged(True)`` plugs it back: a new pty under the same link name and a new session, as a
device that enumerates again (the host must open the name again).
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import select
import selectors
import struct
import termios
import threading
import tty
from pathlib import Path

from estimator.errors import PortError
from firmware_sim.port_io import (
    OUTBOX_BYTES,
    POLL_S,
    READ_CHUNK,
    Outbox,
    Session,
    SessionFactory,
    Tap,
    Waker,
    halt_thread,
    safe_feed,
    tap_bytes,
)
from firmware_sim.serial_line import SerialLine

log = logging.getLogger("firmware_sim.ports")

ABSENT_POLL_S = 0.05
"""How often a pty that tracks its host looks for one while none has it open."""


class PtyPort:
    """A pty pair: the device talks on the master; the slave is linked as RUN/<name>.pty for the host
    (or RUN/<link_name>, as udev names a real device): the link is made atomically, replaces the one a
    previous start left, and is removed on stop only while it still points at this port's slave.

    With ``absent_bytes`` the port tracks its host, as a USB device sees its port opened and closed:
    while no host has the slave open, what the device sends waits in its own buffer of
    ``absent_bytes`` (whole messages, the newest dropped), and a host that opens the port gets that
    buffer, not everything sent while it was away; while a host has it open, ``outbox_bytes`` wait
    beyond the kernel's buffer. Without it the port holds the slave open itself and never knows.
    """

    def __init__(self, run_dir: str | Path, name: str, connect: SessionFactory,
                 serial_line: SerialLine | None = None, outbox_bytes: int = OUTBOX_BYTES,
                 absent_bytes: int | None = None, link_name: str | None = None) -> None:
        self.link_path = Path(run_dir) / (link_name or f"{name}.pty")
        self.name = name
        self.device = ""
        """The slave's own name (/dev/pts/N) while the port is open, else empty."""
        self._connect = connect
        self.line = serial_line or SerialLine()
        self._waker = Waker()
        self._outbox_bytes, self._absent_bytes = outbox_bytes, absent_bytes
        self.host_present = absent_bytes is None
        """Whether a host has the slave open (always True when the port does not track it)."""
        limit = outbox_bytes if absent_bytes is None else absent_bytes
        self._outbox = Outbox(self._waker.wake, limit_bytes=limit,
                               on_sent=lambda data: tap_bytes(self.tap, self.name, "from_device", data))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = self._slave = -1
        self._session: Session | None = None
        self.tap: Tap | None = None
        self._want_plugged = True
        self.plugged = False
        """The pty exists (started and not unplugged by set_plugged)."""
        self.unplugs = 0

    @property
    def path(self) -> str:
        """The stable name a host opens."""
        return str(self.link_path)

    def start(self) -> PtyPort:
        """Open the pty (raw), link its slave under the run folder, start serving."""
        self._open()
        self._thread = threading.Thread(target=self._run, name=f"firmware_sim-pty-{self.name}", daemon=True)
        self._thread.start()
        return self

    def _open(self) -> None:
        """A new pty linked under the name, and the device's session on it."""
        self.host_present = self._absent_bytes is None
        limit = self._outbox_bytes if self._absent_bytes is None else self._absent_bytes
        self._outbox.retarget(limit, None, clear=True)
        try:
            self._master, self._slave = os.openpty()
            tty.setraw(self._slave)
            os.set_blocking(self._master, False)
            if self.host_present:
                self._outbox.direct = self._send_master
            self.device = os.ttyname(self._slave)
            self.link_path.parent.mkdir(parents=True, exist_ok=True)
            self._link()
            if not self.host_present:  # only hosts hold the slave: the master reads EIO without one
                os.close(self._slave)
                self._slave = -1
                fcntl.ioctl(self._master, termios.TIOCPKT, struct.pack("i", 1))  # and sees input flushes
        except OSError as exc:
            self._unlink()
            self._close_fds()
            raise PortError(f"cannot create pty {self.link_path}: {exc}") from exc
        self.plugged = True
        self._session = self._connect(self._write)

    def set_plugged(self, on: bool) -> None:
        """Unplug the device (the pty closed, its link removed, the session ended) or plug it back (a
        new pty under the same name); the serving thread does it at once."""
        if on != self._want_plugged:
            self._want_plugged = on
            self._waker.wake()

    def _unplug(self, sel: selectors.BaseSelector) -> None:
        """The device is gone: no link, no pty (a host's fd is hung up), no session, nothing waiting."""
        with contextlib.suppress(KeyError, ValueError):
            sel.unregister(self._master)
        self.plugged = False
        self._unlink()
        self._outbox.retarget(self._outbox_bytes, None, clear=True)
        self._end_session()
        self._close_fds()
        self.unplugs += 1

    def _replug(self, sel: selectors.BaseSelector) -> None:
        try:
            self._open()
        except PortError as exc:  # tried again at the next poll
            log.warning("%s: %s", self.name, exc)
            self._stop.wait(POLL_S)
            return
        sel.register(self._master, selectors.EVENT_READ)

    def _apply_plug(self, sel: selectors.BaseSelector) -> None:
        if self._want_plugged and not self.plugged:
            self._replug(sel)
        elif not self._want_plugged and self.plugged:
            self._unplug(sel)

    def _end_session(self) -> None:
        if self._session is not None:
            self._session.close()
            self._session = None

    def _link(self) -> None:
        """Point the link at the slave atomically: a temporary link renamed over the old one, so a host
        opening the name sees the previous pty or this one, never no file."""
        temp = self.link_path.with_name(f".{self.link_path.name}.{os.getpid()}.tmp")
        with contextlib.suppress(FileNotFoundError):
            temp.unlink()
        temp.symlink_to(self.device)
        os.replace(temp, self.link_path)

    def _unlink(self) -> None:
        """Remove the link if it still points at this port's slave (a later start may own it now)."""
        with contextlib.suppress(OSError):
            if self.device and os.readlink(self.link_path) == self.device:
                self.link_path.unlink()
        self.device = ""

    def _send_master(self, data: bytes) -> int:
        return os.write(self._master, data)

    def _write(self, data: bytes) -> bool:
        """One message of the device; False when the port dropped it whole (its buffer full)."""
        if self.plugged:
            return self._outbox.put(self.line.push(data))
        return True

    def _host_came(self) -> None:
        self.host_present = True
        self._outbox.retarget(self._outbox_bytes, self._send_master)

    def _host_left(self, absent_bytes: int) -> None:
        """The last host closed the port: what waited for it is gone; the device's buffer fills now."""
        self.host_present = False
        self._outbox.retarget(absent_bytes, None, clear=True)

    def _look_for_host(self) -> None:
        """While no host has the port open: a read says EIO until one opens it."""
        self._wait_for_waker(ABSENT_POLL_S)  # a plug request or a stop wakes it at once
        try:
            packet = os.read(self._master, READ_CHUNK)
        except (BlockingIOError, InterruptedError):
            packet = b""
        except OSError:
            return
        self._host_came()
        if packet[:1] == b"\x00":
            self._feed(packet[1:])

    def _packet(self, packet: bytes) -> None:
        """A read of the tracking master (packet mode): data, or a host flushing its input."""
        if packet[:1] == b"\x00":
            self._feed(packet[1:])
        elif packet and packet[0] & termios.TIOCPKT_FLUSHREAD:
            # a host opened the port (pyserial flushes then) or flushed it: what waited for it is
            # dropped, as the kernel drops its tty buffer (this also covers a close and reopen
            # too quick for the EIO in between to be seen)
            self._outbox.retarget(self._outbox_bytes, self._send_master, clear=True)

    def _wait_for_waker(self, timeout_s: float) -> bool:
        """Sleep up to timeout_s unless woken (a stop, a plug request); True when woken."""
        ready, _, _ = select.select([self._waker.r], [], [], timeout_s)
        if ready:
            self._waker.drain()
        return bool(ready)

    def tick(self, now_s: float) -> None:
        """Let a paced line carry the bytes that fit into the simulated time elapsed (lost if unplugged)."""
        data = self.line.release(now_s)
        if self.plugged:
            self._outbox.put(data)

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._waker.r, selectors.EVENT_READ)
        sel.register(self._master, selectors.EVENT_READ)
        try:
            while not self._stop.is_set():
                self._apply_plug(sel)
                if not self.plugged:
                    self._wait_for_waker(POLL_S)
                    continue
                if not self.host_present:
                    self._look_for_host()
                    continue
                events = selectors.EVENT_READ | (selectors.EVENT_WRITE if self._outbox.pending() else 0)
                sel.modify(self._master, events)
                for key, mask in sel.select(POLL_S):
                    if key.fd == self._waker.r:
                        self._waker.drain()
                        continue
                    if mask & selectors.EVENT_READ:
                        self._read_master()
                    if mask & selectors.EVENT_WRITE and self.host_present:
                        self._outbox.send_with(self._send_master)
        finally:
            sel.close()

    def _read_master(self) -> None:
        try:
            data = os.read(self._master, READ_CHUNK)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            if self._absent_bytes is not None:
                self._host_left(self._absent_bytes)
            else:
                self._stop.wait(POLL_S)
            return
        if self._absent_bytes is not None:
            self._packet(data)
        else:
            self._feed(data)

    def _feed(self, data: bytes) -> None:
        if data and self._session is not None:
            tap_bytes(self.tap, self.name, "to_device", data)
            safe_feed(self._session, data, self.name)

    def stop(self) -> None:
        """Remove the link (while it is ours), stop serving, close the fds."""
        self._unlink()
        self._outbox.direct = None
        halt_thread(self)
        self._end_session()
        self._close_fds()
        self._waker.close()

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1
