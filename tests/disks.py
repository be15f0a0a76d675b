"""A small disk for the tests of a full disk: a tmpfs mounted for a block, where the machine allows it."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest


@contextmanager
def small_disk(size: str) -> Iterator[Path]:
    """A tmpfs of ``size`` mounted for the block (skips the test where mounting is not permitted)."""
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("a full disk needs a small tmpfs: mounting one needs root and mount(8)")
    folder = Path(tempfile.mkdtemp(prefix="rover-full-disk-"))
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        folder.rmdir()
        pytest.skip(f"cannot mount a tmpfs here (a container without CAP_SYS_ADMIN?): {done.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)
        folder.rmdir()


def fill(disk: Path) -> int:
    """Fill ``disk`` with one file until the file system refuses a byte more; the bytes written."""
    written = 0
    with open(disk / "filler", "wb", buffering=0) as f:
        for size in (1 << 16, 1 << 10, 1):
            try:
                while True:
                    written += f.write(b"x" * size)
            except OSError:
                continue
    return written
