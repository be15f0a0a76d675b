"""The faults the onboard saw during a run, in onboard time, and the true cause first when a run ends on one.

Data faults (replies dropped, lines lost or rejected, attitude flagged, the AMU restarted) are tallied
by kind (``FaultTally``): first and last onboard time, and count.

A port loss is counted by its driver (``port_losses`` in the LRF's, the CAN bus's or the serial AMU's
stats); the log notes when each count grows, and when that device delivers data again (recovered).
A silence watch fires later than the loss that silenced the device (the motor-status watch waits
``[can] silence_s``), so a run that ends on a device fault names first the port losses its devices have
not recovered from, with their onboard time, then the watch's message.

Onboard time: wall seconds since the onboard app started, on its monotonic clock (data time stays
device time; this clock only says when the onboard saw a fault).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass


def port_losses(device: object) -> int:
    """The ``port_losses`` count of a driver's stats (a dataclass or a dict); 0 when it has none."""
    stats = getattr(device, "stats", None)
    value = stats.get("port_losses", 0) if isinstance(stats, dict) else getattr(stats, "port_losses", 0)
    return value if isinstance(value, int) else 0


@dataclass
class PortLoss:
    """One port loss: the device, when the onboard saw it, and when its data came back (None: not yet)."""

    device: str
    t_onboard_s: float
    back_s: float | None = None

    def as_dict(self) -> dict[str, object]:
        """The loss as a fault of the summary."""
        back = None if self.back_s is None else round(self.back_s, 3)
        t = round(self.t_onboard_s, 3)
        return {"kind": "port_lost", "device": self.device, "t_onboard_s": t, "last_onboard_s": t,
                "count": 1, "data_back_at_onboard_s": back}


@dataclass
class FaultSeen:
    """One kind of data fault of one device: when the onboard first and last saw it, and how often."""

    kind: str
    device: str
    t_onboard_s: float
    last_onboard_s: float
    count: int = 0

    def as_dict(self) -> dict[str, object]:
        """The fault as an entry of the summary's ``faults``."""
        return {"kind": self.kind, "device": self.device, "t_onboard_s": round(self.t_onboard_s, 3),
                "last_onboard_s": round(self.last_onboard_s, 3), "count": self.count}


class FaultTally:
    """Data faults by kind (bad replies, lost and rejected lines, flagged attitude, AMU restarts)."""

    def __init__(self, onboard_s: Callable[[], float]) -> None:
        self.onboard_s = onboard_s
        self.kinds: dict[tuple[str, str], FaultSeen] = {}
        self.latest: str = ""
        """The kind seen last."""

    def seen(self, kind: str, device: str, n: int = 1) -> None:
        """``n`` occurrences of ``kind`` on ``device`` now."""
        if n <= 0:
            return
        now = self.onboard_s()
        entry = self.kinds.setdefault((kind, device), FaultSeen(kind, device, now, now))
        entry.last_onboard_s, entry.count = now, entry.count + n
        self.latest = kind

    def entries(self) -> list[FaultSeen]:
        """Every kind seen."""
        return list(self.kinds.values())


class FaultLog:
    """Port losses of the watched drivers, noted after each poll, and the cause of a run's end."""

    def __init__(self, onboard_s: Callable[[], float]) -> None:
        self.onboard_s = onboard_s
        self._sources: dict[str, tuple[Callable[[], int], int]] = {}
        self.losses: list[PortLoss] = []

    def watch(self, device: str, count: Callable[[], int]) -> None:
        """Follow one device's port-loss count."""
        self._sources[device] = (count, count())

    def update(self, delivered: Iterable[str]) -> None:
        """After a poll: new losses are noted; a device that ``delivered`` data is back from its losses."""
        now = None
        for device, (count, seen) in self._sources.items():
            n = count()
            if n > seen:
                now = self.onboard_s() if now is None else now
                self.losses.append(PortLoss(device, now))
                self._sources[device] = (count, n)
        for device in delivered:
            for loss in self.losses:
                if loss.device == device and loss.back_s is None:
                    loss.back_s = self.onboard_s() if now is None else now

    def open_losses(self) -> list[PortLoss]:
        """The losses whose device has delivered nothing since."""
        return [loss for loss in self.losses if loss.back_s is None]

    def cause(self, failure: str) -> str:
        """``failure`` with the unrecovered port losses before it, the earliest first."""
        first = "; ".join(f"{loss.device}: port lost at onboard t={loss.t_onboard_s:.3f} s (no data since)"
                          for loss in self.open_losses())
        return f"{first}; then {failure}" if first else failure
