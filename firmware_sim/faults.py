"""Fault injection of the emulators: seeded, configured per device, applied at the wire."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimator.errors import ConfigError


def _check_prob(owner: str, name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise ConfigError(f"{owner}.{name}={value!r}: a probability in 0..1")


@dataclass(frozen=True)
class ScipFaults:
    """LRF faults: per streamed scan drop it, answer 0M (unstable) or flip one bit; a failed laser."""

    drop_scan_prob: float = 0.0
    unstable_prob: float = 0.0
    corrupt_prob: float = 0.0
    laser_malfunction: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop_scan_prob", "unstable_prob", "corrupt_prob"):
            _check_prob("ScipFaults", name, getattr(self, name))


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
class CanFaults:
    """CAN-device faults: per frame, drop it; go silent from a simulated time on (a dead device)."""

    drop_frame_prob: float = 0.0
    silent_after_s: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        _check_prob("CanFaults", "drop_frame_prob", self.drop_frame_prob)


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
