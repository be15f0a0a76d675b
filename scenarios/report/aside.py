"""Figures of a run's page drawn at the same time as the others, by a forked helper process.

The page's heaviest figures (the height maps, then the mesh errors: about half of its drawing) are drawn
by a fork of the process writing the page while that process draws the rest; the helper sends the figures
(PNG bytes, thumbnails, or why not) back on a pipe and ends. It draws with the same code on the same run
folder, so the page is the same; on a machine with a core to spare (the end of a suite, one run alone)
the page comes out sooner, on a busy one it costs no more CPU than drawing them in turn. The helper is in
the writer's process group, so a run stopped or timed out stops it too. Where a fork cannot be had (no
``os.fork``, another thread alive: forking it could hang the helper) or the helper fails, the writer draws
those figures itself.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

ASIDE = ("height_maps", "mesh_errors")
"""The figures the helper draws."""


class Aside:
    """A helper drawing figures: ``collect`` waits for them (an empty dict when it failed)."""

    def __init__(self, pid: int, fd: int) -> None:
        self.pid, self.fd = pid, fd

    def collect(self) -> dict[str, Any]:
        """The helper's figures by name once it ended; {} when it sent none whole."""
        chunks = []
        try:
            while chunk := os.read(self.fd, 1 << 20):
                chunks.append(chunk)
        except OSError:
            chunks = []
        finally:
            os.close(self.fd)
        _, status = os.waitpid(self.pid, 0)
        if os.waitstatus_to_exitcode(status) != 0 or not chunks:
            return {}
        try:
            made = pickle.loads(b"".join(chunks))
        except Exception:  # a cut message: drawn again by the writer
            return {}
        return {m.name: m for m in made}


def start_aside(data: Any, specs: Sequence[Any], draw: Callable[[Any, Any], Any]) -> Aside | None:
    """Fork a helper drawing ``draw(spec, data)`` for each spec; None where it cannot be had."""
    if not specs or not hasattr(os, "fork") or threading.active_count() != 1 or (os.cpu_count() or 1) < 2:
        return None
    read_fd, write_fd = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        pid = os.fork()
    except OSError:
        os.close(read_fd)
        os.close(write_fd)
        return None
    if pid == 0:  # the helper: never returns
        os.close(read_fd)
        _helper(data, specs, draw, write_fd)
    os.close(write_fd)
    return Aside(pid, read_fd)


def _helper(data: Any, specs: Sequence[Any], draw: Callable[[Any, Any], Any], fd: int) -> None:
    code = 1
    try:
        payload = pickle.dumps([draw(spec, data) for spec in specs])
        with os.fdopen(fd, "wb") as out:
            out.write(payload)
        code = 0
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)
