"""The SLCAN adapter's status flags (the Lawicel ``F`` command), read beside python-can's unchanged ``slcan``.

python-can's ``slcan`` client has no ``F`` read: it sends no ``F``, drops an ``Fxx`` reply line like any
line that is no frame, and its ``bus.state`` stays ACTIVE (it reads no error frames either). The onboard
reads the adapter through its own port class (``buffered://``, estimator/drivers/protocol_buffered.py),
which sees every byte python-can reads: ``StatusReplies`` picks the ``F`` replies out of them as they go by,
and the onboard writes ``F`` on the same port (estimator/onboard/adapter_status.py). The replies still
reach python-can, which passes over them as before.

Flags (Lawicel, the SJA1000's): bit 0 receive FIFO full, 1 transmit FIFO full, 2 error warning, 3 data
overrun, 5 error passive, 6 arbitration lost, 7 bus error. Lawicel has no bus-off bit: a controller on
its way to bus-off shows error warning, error passive and bus error.
"""

from __future__ import annotations

import re
from collections import deque

FLAG_NAMES = {0x01: "rx_fifo_full", 0x02: "tx_fifo_full", 0x04: "error_warning", 0x08: "data_overrun",
              0x20: "error_passive", 0x40: "arbitration_lost", 0x80: "bus_error"}
"""Each status flag's bit and the name the onboard reports it by."""
STATUS_REQUEST = b"F\r"
"""The Lawicel command that asks for the status flags."""
_REPLY = re.compile(rb"(?<=[\r\x07])F([0-9A-Fa-f]{2})\r")
_MAX_PARTIAL = 64
"""Bytes of an unfinished line kept for the next chunk (the longest SLCAN line is shorter)."""


def flag_names(flags: int) -> list[str]:
    """The names of the flags set in ``flags``, lowest bit first."""
    return [name for bit, name in FLAG_NAMES.items() if flags & bit]


class StatusReplies:
    """The ``F`` replies in a byte stream fed chunk by chunk (a line may span two chunks)."""

    def __init__(self, maxlen: int = 256) -> None:
        self._partial = b""
        self._replies: deque[int] = deque(maxlen=maxlen)
        self.seen = 0
        """Replies seen so far."""

    def feed(self, data: bytes) -> None:
        """Bytes as read from the adapter."""
        if not data:
            return
        text = b"\r" + self._partial + data  # a reply starts a line: after a CR, a BEL, or the start
        for match in _REPLY.finditer(text):
            self._replies.append(int(match.group(1), 16))
            self.seen += 1
        cut = max(text.rfind(b"\r"), text.rfind(b"\x07"))
        rest = text[cut + 1:]
        self._partial = rest if len(rest) <= _MAX_PARTIAL else b""

    def take(self) -> list[int]:
        """The flags of the replies since the last call, in order."""
        out = list(self._replies)
        self._replies.clear()
        return out
