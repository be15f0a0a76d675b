"""Unwrapping of the devices' wrapping millisecond counters into seconds of device time."""

from __future__ import annotations

from estimator.errors import ConfigError


class CounterUnwrapper:
    """A wrapping ms counter (24 bits by default) made continuous; a small step back stays a step back."""

    def __init__(self, bits: int = 24) -> None:
        if not isinstance(bits, int) or not 8 <= bits <= 64:
            raise ConfigError(f"CounterUnwrapper.bits={bits!r}: allowed 8..64")
        self._mod = 1 << bits
        self._last_raw: int | None = None
        self._total = 0
        self.wraps = 0

    def update_ms(self, raw_ms: int) -> int:
        """The unwrapped count of a new raw value (a jump of less than half the range either way)."""
        raw = int(raw_ms) % self._mod
        if self._last_raw is None:
            self._total = raw
        else:
            step = (raw - self._last_raw) % self._mod
            if step >= self._mod // 2:
                step -= self._mod
            if raw < self._last_raw and step > 0:
                self.wraps += 1
            self._total += step
        self._last_raw = raw
        return self._total

    def update_s(self, raw_ms: int) -> float:
        """``update_ms`` in seconds."""
        return self.update_ms(raw_ms) / 1000.0
