"""Is there an SLCAN (Lawicel) adapter on this serial channel? Asked before python-can opens it.

python-can's ``slcan`` bus opens any serial port without checking that an adapter answers, so a
silent port or one carrying another protocol (an LRF's SCIP, a terminal) would give a bus that
never receives. The probe sends empty lines (which flush a half-typed command) and the version
command ``V``; a Lawicel adapter answers each with CR, BEL, or ``V`` plus four digits and CR.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable

import serial

from estimator.drivers.transport import close_quietly, open_port
from estimator.errors import DeviceError, DeviceTimeout

PROBE = b"\r\r\rV\r"
PROBE_TIMEOUT_S = 1.0
"""How long the adapter has to answer the probe (a real one answers within milliseconds)."""
_SLCAN_REPLY = re.compile(rb"^(?:[\r\x07]|V[0-9A-Za-z]{4}\r)+$")
"""Only CR, BEL and a version line: the bytes an idle Lawicel adapter sends to the probe."""
_VERSION = re.compile(rb"V[0-9A-Za-z]{4}\r")


def probe_slcan(channel: str, *, name: str = "can", timeout_s: float = PROBE_TIMEOUT_S,
                baudrate: int = 115200, monotonic: Callable[[], float] = time.monotonic) -> str:
    """The adapter's version answer on ``channel``; DeviceTimeout (silent) or DeviceError (wrong protocol).

    Frames the adapter may already be forwarding (an open channel) are tolerated beside the answer.
    """
    port = open_port(channel.split("@")[0], timeout_s=0.02, baudrate=baudrate, name=name)
    seen = bytearray()
    try:
        port.reset_input_buffer()
        port.write(PROBE)
        deadline = monotonic() + timeout_s
        while monotonic() < deadline:
            seen += port.read(4096)
            version = _VERSION.search(seen)
            if version is not None:
                return version.group(0)[1:-1].decode("ascii")
            if len(seen) >= 4 and seen.count(b"\r") + seen.count(b"\x07") >= 4 and _SLCAN_REPLY.match(seen):
                return "?"  # an adapter that answers BEL to V: still Lawicel
    except (serial.SerialException, OSError) as exc:
        raise DeviceError(f"{name}: slcan:{channel}: the port failed during the probe: {exc}") from exc
    finally:
        close_quietly(port)
    if not seen:
        raise DeviceTimeout(f"{name}: slcan:{channel}: no SLCAN reply to V within {timeout_s:g} s "
                            "(the port stayed silent: no adapter?)")
    raise DeviceError(f"{name}: slcan:{channel}: bytes but no SLCAN reply within {timeout_s:g} s "
                      f"(wrong protocol? first bytes {bytes(seen[:48])!r})", raw=bytes(seen))
