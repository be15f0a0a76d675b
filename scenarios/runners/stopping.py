"""A run stopped by a signal: ``rover-bench run`` turns SIGTERM and SIGINT into a request the runners see
at their next step, so the run ends through its own cleanup (the onboard stopped by its pid, the
devices closed, the truth's temporary chunks removed, the recording finished with its footer).

The first signal only asks (``requested``); the runners' stepping loops call ``check``, which raises
``RunStopped`` (a BaseException, so no ``except Exception`` of a runner takes it for a failure of its
own). A second signal raises ``RunStopped`` at once, wherever the main thread is (the cleanup in the
``finally`` blocks still runs). A runner called outside ``handle_signals`` (tests, campaigns) is never
stopped this way.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

SIGNALS = (signal.SIGTERM, signal.SIGINT)
"""The signals that stop a run (a service manager's stop, the terminal's Ctrl-C)."""


class RunStopped(BaseException):
    """The run was stopped by a signal before its end (``name``: SIGTERM or SIGINT)."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        self.name = signal.Signals(self.signum).name
        super().__init__(f"signal: {self.name}: the run was stopped before its end")

    @property
    def exit_code(self) -> int:
        """The conventional exit code of a command ended by this signal: 128 + its number."""
        return 128 + self.signum


class _Request:
    """The signal received (None until one came)."""

    signum: int | None = None
    count: int = 0


_REQUEST = _Request()


def requested() -> bool:
    """True once a stopping signal came (the stepping loops end at their next pass)."""
    return _REQUEST.signum is not None


def check() -> None:
    """Raise RunStopped when a stopping signal came."""
    if _REQUEST.signum is not None:
        raise RunStopped(_REQUEST.signum)


def received() -> RunStopped | None:
    """The stop of the signal that came, if any."""
    return None if _REQUEST.signum is None else RunStopped(_REQUEST.signum)


def _handler(signum: int, frame: FrameType | None) -> None:
    _REQUEST.count += 1
    if _REQUEST.signum is None:
        _REQUEST.signum = signum
        return
    raise RunStopped(_REQUEST.signum)


@contextmanager
def handle_signals() -> Iterator[None]:
    """SIGTERM and SIGINT ask the run to stop for the with-block (the previous handlers restored after)."""
    _REQUEST.signum, _REQUEST.count = None, 0
    previous = {sig: signal.signal(sig, _handler) for sig in SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
