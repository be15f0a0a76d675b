"""The SLCAN adapter's status flags, asked for every ``STATUS_POLL_S``, reported as faults of device ``can``.

python-can's ``slcan`` client cannot tell the adapter's state (no ``F`` read, no error frames, ``bus.state``
always ACTIVE); the onboard's own port under it can (estimator/drivers/slcan_status.py). Each step the app
calls ``poll``: the replies read since are taken, each flag set is a fault of its name (``bus_error``,
``error_passive``, ``error_warning``, ``rx_fifo_full``, ...: ``FLAG_NAMES``) of device ``can``, and every
``STATUS_POLL_S`` of onboard time ``F`` is written again. A bus-off (Lawicel has no bit for it) shows as
bus error + error passive + error warning, within ``STATUS_POLL_S`` and the onboard's pass; a port without
the reader (a replay, a socket URL) is never asked.
"""

from __future__ import annotations

from collections.abc import Callable

from estimator.drivers.slcan_status import STATUS_REQUEST, StatusReplies, flag_names

STATUS_POLL_S = 0.1
"""Onboard seconds between two status requests (``F``: 4 bytes each way)."""


class AdapterStatus:
    """Asks the adapter for its flags and reports each one set (``seen(kind, "can")``)."""

    def __init__(self, port: Callable[[], object | None], onboard_s: Callable[[], float],
                 seen: Callable[[str, str], None], every_s: float = STATUS_POLL_S) -> None:
        self.port = port
        self.onboard_s = onboard_s
        self.seen = seen
        self.every_s = float(every_s)
        self._asked_s = -float("inf")
        self.requests = 0
        self.replies = 0
        self.flags_seen = 0
        """Replies with a flag set."""
        self.last_flags = 0

    def poll(self) -> None:
        """Take the replies read since the last pass; ask again when it is due."""
        port = self.port()
        replies = getattr(port, "status_replies", None)
        if not isinstance(replies, StatusReplies):
            return
        for flags in replies.take():
            self.replies += 1
            self.last_flags = flags
            self.flags_seen += int(flags != 0)
            for name in flag_names(flags):
                self.seen(name, "can")
        now = self.onboard_s()
        write = getattr(port, "write", None)
        if callable(write) and now - self._asked_s >= self.every_s:
            self._asked_s = now
            try:
                write(STATUS_REQUEST)
                self.requests += 1
            except (OSError, ValueError):  # the port went away: the bus reopens it (port_lost)
                return

    def summary(self) -> dict[str, int]:
        """The summary's ``adapter_status``: requests, replies, those with a flag, the last flags."""
        return {"requests": self.requests, "replies": self.replies, "flagged": self.flags_seen,
                "last_flags": self.last_flags}
