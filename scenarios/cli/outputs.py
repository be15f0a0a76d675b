"""Output paths of the CLI checked before any work starts: a run that cannot write its result must not
run for minutes first. Nothing is created: the nearest folder that exists on the way to the path must
be a folder a file can be written in, and the path itself must not be of the wrong kind or read-only.
The error names the option, the path and why."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from estimator.errors import ConfigError


def _writable_dir(option: str, folder: Path) -> None:
    """The folder, or the nearest existing one above it, takes a new file (a probe, removed at once)."""
    existing = folder.absolute()
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{option} {folder}: {existing} is not a folder, nothing can be created below it")
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-check.", dir=existing)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"{option} {folder}: cannot write in {existing}: {exc.strerror or exc}") from None


def check_output_dir(option: str, folder: Path | None) -> None:
    """ConfigError unless ``folder`` (an output folder option) can be created and written."""
    if folder is None:
        return
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"{option} {folder}: exists and is not a folder")
    _writable_dir(option, folder)


def check_output_file(option: str, path: Path | None) -> None:
    """ConfigError unless the file ``path`` (an output file option) can be written."""
    if path is None:
        return
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a folder, expected a file path")
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(f"{option} {path}: the file exists and is not writable")
    _writable_dir(option, path.parent if str(path.parent) else Path("."))
