"""Output paths of the CLI checked before any work starts: a run that cannot write its result must not
run for minutes first. A folder is created and proven writable; a file's folder likewise, and the file
itself must not be a folder or read-only. The error names the option, the path and why."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from estimator.errors import ConfigError


def _writable_dir(option: str, folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-check.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"{option} {folder}: cannot write there: {exc.strerror or exc}") from None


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
