"""Atomic output files: written to a temporary name in the same folder, then renamed over the target.

A reader (the bench's judge, the GSE) sees either the previous complete file or the new complete one,
never a partial one, even when the program is killed while writing. The file is created under the user's
umask, as a plain ``open`` would (mkstemp's files are private, 0600, which other users of a shared output
folder could not read). A full disk leaves no temporary file either: the error is then a DiskFullError
naming the file and the space left.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np

from estimator.errors import DiskFullError, is_disk_full


def write_atomic(path: str | Path, write: Callable[[IO[bytes]], object]) -> Path:
    """Call ``write(file)`` on a temporary file beside ``path``, flush it to disk, rename it to ``path``."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.{uuid.uuid4().hex}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if is_disk_full(exc) and not isinstance(exc, DiskFullError):
            raise DiskFullError.of(exc, path) from exc  # type: ignore[arg-type]  # an OSError
        raise
    return path


def savez_atomic(path: str | Path, **arrays: np.ndarray) -> Path:
    """``np.savez_compressed`` to exactly ``path``, atomically."""
    return write_atomic(path, lambda f: np.savez_compressed(f, allow_pickle=True, **arrays))


def write_text_atomic(path: str | Path, text: str) -> Path:
    """UTF-8 text to ``path``, atomically."""
    return write_atomic(path, lambda f: f.write(text.encode("utf-8")))


def reserve_file(path: str | Path, text: bytes, size_bytes: int) -> Path:
    """Write ``text`` padded with spaces to ``size_bytes`` and flush it to disk: room taken early, for a
    document that must be written at the end however full the disk is then (``write_over``)."""
    path = Path(path)
    try:
        with open(path, "wb") as f:
            f.write(text + b"\n" + b" " * max(0, size_bytes - len(text) - 2) + b"\n")
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        if is_disk_full(exc):
            path.unlink(missing_ok=True)
            raise DiskFullError.of(exc, path) from exc
        raise
    return path


def write_over(path: str | Path, text: bytes) -> None:
    """Write ``text`` from the start of the file (its existing bytes reused, so a reserved file needs no
    new room), flush it to disk, then cut what is left."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o666)
    try:
        view = memoryview(text)
        while view:
            view = view[os.write(fd, view):]
        os.ftruncate(fd, len(text))
        os.fsync(fd)
    finally:
        os.close(fd)


def check_writable_dir(path: str | Path) -> Path:
    """Create the folder if needed and prove a file can be written in it; OSError naming it otherwise."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    if not path.is_dir():
        raise NotADirectoryError(f"{path} is not a folder")
    fd, tmp = tempfile.mkstemp(prefix=".write-check.", dir=path)
    os.close(fd)
    os.unlink(tmp)
    return path
