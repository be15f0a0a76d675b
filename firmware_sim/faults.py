"""Fault injection of the emulators: seeded, configured per device, applied at the wire."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from estimator.validation import Validated, flag, integer, number


def _probability(default: float, doc: str) -> Any:
    """A probability field (0..1)."""
    return number(default, 0.0, 1.0, doc=doc)


@dataclass(frozen=True)
class ScipFaults(Validated):
    """LRF faults: per streamed scan drop it, answer 0M (unstable) or flip one bit; a failed laser."""

    drop_scan_prob: float = _probability(0.0, "a streamed scan is lost")
    unstable_prob: float = _probability(0.0, "a streamed scan is answered 0M (unstable)")
    corrupt_prob: float = _probability(0.0, "one bit of a reply is flipped")
    laser_malfunction: bool = flag(False)
    seed: int = integer(0)


class ScipFaultState:
    """The random state of the LRF faults (one Generator from the seed)."""

    def __init__(self, faults: ScipFaults) -> None:
        self.faults = faults
        self.rng = np.random.default_rng(faults.seed)
        self.dropped = self.unstable = self.corrupted = 0

    def drop(self) -> bool:
        """True when this scan is lost."""
        hit = self.faults.drop_scan_prob > 0 and self.rng.random() < self.faults.drop_scan_prob
        self.dropped += int(hit)
        return bool(hit)

    def unstable_now(self) -> bool:
        """True when this scan is answered 0M."""
        hit = self.faults.unstable_prob > 0 and self.rng.random() < self.faults.unstable_prob
        self.unstable += int(hit)
        return bool(hit)

    def corrupt(self, reply: bytes) -> bytes:
        """The reply, maybe with one bit flipped in one data character (never an LF)."""
        if not (self.faults.corrupt_prob > 0 and self.rng.random() < self.faults.corrupt_prob):
            return reply
        buf = bytearray(reply)
        candidates = [i for i, b in enumerate(buf) if b != 0x0A]
        i = candidates[int(self.rng.integers(len(candidates)))]
        buf[i] ^= 0x01
        if buf[i] == 0x0A:
            buf[i] ^= 0x03
        self.corrupted += 1
        return bytes(buf)


@dataclass(frozen=True)
class CanFaults(Validated):
    """CAN-device faults: per frame, drop it; go silent from a simulated time on (a dead device)."""

    drop_frame_prob: float = _probability(0.0, "a frame is lost")
    silent_after_s: float | None = number(None, optional=True, doc="simulated time the device goes silent")
    seed: int = integer(0)


class CanFaultState:
    """The random state of a CAN device's faults."""

    def __init__(self, faults: CanFaults) -> None:
        self.faults = faults
        self.rng = np.random.default_rng(faults.seed)
        self.dropped = 0

    def lose(self, now_s: float) -> bool:
        """True when the frame sent at now_s is lost."""
        if self.faults.silent_after_s is not None and now_s >= self.faults.silent_after_s:
            self.dropped += 1
            return True
        hit = self.faults.drop_frame_prob > 0 and self.rng.random() < self.faults.drop_frame_prob
        self.dropped += int(hit)
        return bool(hit)
