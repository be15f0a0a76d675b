"""A run's page drawn by two processes at once: the process writing the page and a forked helper take its
figures from one queue, the heaviest first, until none is left.

The queue is a pipe holding one byte per figure (its index), written before the fork: a process takes a
figure by reading one byte (a pipe's one-byte read goes to exactly one reader) and ends at the pipe's end.
The helper sends what it drew (PNG bytes, thumbnails, or why not) back on a second pipe and ends. Both
draw with the same code from the same run folder and each figure is drawn on its own (a new matplotlib
figure, the folder's files read as needed), so the page is the same whoever drew what. The helper is
forked only when a core stands idle at that instant (the last run of a suite, one run alone on a quiet
machine): on a busy machine its copied pages and second reads of the folder cost 20-50 % more CPU than
drawing the figures in turn, for no sooner page. The helper is in the writer's process group, so a run
stopped or timed out stops it too. Where a fork cannot be had (no ``os.fork``, one core, another thread
alive in the writer: forking it could hang the helper), the writer draws every figure; a figure the helper
took and did not send (it failed) is drawn by the writer afterwards.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

HEAVIEST_FIRST = ("height_maps", "attitude", "slip", "criteria", "lines", "mesh_errors", "faults")
"""The order the figures are taken in (their drawing times on real runs, the longest first)."""


def helper_possible() -> bool:
    """Whether a helper can be forked here (os.fork, two cores or more, this thread alone)."""
    return hasattr(os, "fork") and (os.cpu_count() or 1) >= 2 and threading.active_count() == 1


def core_idle() -> bool:
    """Whether a core stands idle now: fewer tasks runnable this instant (this one among them) than cores
    (Linux's /proc/loadavg; False where it cannot be read)."""
    try:
        running = int(Path("/proc/loadavg").read_text().split()[3].split("/")[0])
    except (OSError, ValueError, IndexError):
        return False
    return running < (os.cpu_count() or 1)


def draw_all(data: Any, specs: Sequence[Any], draw: Callable[[Any, Any], Any], helper: bool = True,
             only_idle: bool = True) -> list:
    """``draw(spec, data)`` for every spec, in the specs' order, shared with a forked helper when it can be
    had (``helper``) and, with ``only_idle``, a core stands idle (on a busy machine the helper's copied
    pages and second reads of the folder cost more than it saves)."""
    drawn: dict[int, Any] = {}
    if helper and helper_possible() and len(specs) > 1 and (not only_idle or core_idle()):
        drawn = _shared(data, specs, draw)
    return [drawn[i] if i in drawn else draw(spec, data) for i, spec in enumerate(specs)]


def _order(specs: Sequence[Any]) -> bytes:
    rank = {name: k for k, name in enumerate(HEAVIEST_FIRST)}
    return bytes(sorted(range(len(specs)), key=lambda i: rank.get(specs[i].name, len(rank))))


def _shared(data: Any, specs: Sequence[Any], draw: Callable[[Any, Any], Any]) -> dict[int, Any]:
    """The figures the writer and the helper drew, by index (those the helper took and lost are left out)."""
    queue_r, queue_w = os.pipe()
    os.write(queue_w, _order(specs))  # a few bytes: within the pipe's buffer
    os.close(queue_w)
    back_r, back_w = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        pid = os.fork()
    except OSError:
        pid = -1
    if pid == 0:  # the helper: never returns
        os.close(back_r)
        _helper(data, specs, draw, queue_r, back_w)
    os.close(back_w)
    try:
        drawn = _take(data, specs, draw, queue_r)
    finally:
        os.close(queue_r)
    if pid > 0:
        drawn.update(_collect(pid, back_r))
    else:
        os.close(back_r)
    return drawn


def _take(data: Any, specs: Sequence[Any], draw: Callable[[Any, Any], Any], queue: int) -> dict[int, Any]:
    """Draw figures taken from the queue until it is empty."""
    drawn = {}
    while taken := os.read(queue, 1):
        drawn[taken[0]] = draw(specs[taken[0]], data)
    return drawn


def _collect(pid: int, fd: int) -> dict[int, Any]:
    """What the helper sent once it ended; {} when it sent nothing whole."""
    chunks = []
    try:
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
    except OSError:
        chunks = []
    finally:
        os.close(fd)
    _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0 or not chunks:
        return {}
    try:
        return dict(pickle.loads(b"".join(chunks)))
    except Exception:  # a cut message: the writer draws those figures again
        return {}


def _helper(data: Any, specs: Sequence[Any], draw: Callable[[Any, Any], Any], queue: int, fd: int) -> None:
    code = 1
    try:
        payload = pickle.dumps(_take(data, specs, draw, queue))
        with os.fdopen(fd, "wb") as out:
            out.write(payload)
        code = 0
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)
