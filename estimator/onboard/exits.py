"""Exit codes of ``rover-onboard`` and the one place that turns every error into a message and a code.

| code | meaning |
|---|---|
| 0 | the plan ended, or a signal (SIGTERM/SIGINT) stopped it: the summary says which, and where |
| 2 | bad configuration: unreadable, not text, not TOML, a bad value, an unwritable output folder |
| 3 | a device: cannot be opened, stays silent, speaks another protocol, or fell silent during the run; |
| | or the output's disk is full (the file and the space left named) |
| 4 | an internal error (a bug): one line naming it; ``--log-level DEBUG`` adds the traceback |

No error path prints a bare traceback: ``run_guarded`` catches everything but KeyboardInterrupt-free exits.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from pathlib import Path

from estimator.errors import ConfigError, DeviceError, DiskFullError, is_disk_full

EXIT_OK, EXIT_CONFIG, EXIT_DEVICE, EXIT_INTERNAL = 0, 2, 3, 4
"""Exit codes: plan done (or stopped by a signal), bad config, a device fault, an internal error."""
PLAN_DONE_MARK = "rover-onboard: plan done"
"""Printed on stderr when the plan has ended and the last lines are being read (a supervisor's cue)."""

log = logging.getLogger("rover-onboard")


def _error(message: str) -> None:
    print(f"rover-onboard: error: {message}", file=sys.stderr, flush=True)


def check_output_dir(path: str) -> Path:
    """The output folder, created and proven writable before any device is opened; ConfigError if not."""
    from estimator.onboard.atomic import check_writable_dir

    try:
        return check_writable_dir(path)
    except OSError as exc:
        if is_disk_full(exc):  # the environment (exit 3), not the configuration
            raise DiskFullError.of(exc, path) from exc
        raise ConfigError(f"[output] dir={path!r}: cannot write there: {exc}") from exc


def run_guarded(body: Callable[[], int], debug: bool = False) -> int:
    """Run ``body``; every error becomes one message on stderr and its documented exit code."""
    try:
        return body()
    except ConfigError as exc:
        _error(str(exc))
        return EXIT_CONFIG
    except DeviceError as exc:
        _error(f"device: {exc}")
        return EXIT_DEVICE
    except DiskFullError as exc:  # the environment, not a bug
        _error(str(exc))
        return EXIT_DEVICE
    except KeyboardInterrupt:
        _error("interrupted before the plan started")
        return EXIT_OK
    except Exception as exc:  # the last line of defence: a message, not a traceback
        if debug:
            log.exception("internal error")
        _error(f"internal error: {type(exc).__name__}: {exc} (run with --log-level DEBUG for the traceback)")
        return EXIT_INTERNAL
