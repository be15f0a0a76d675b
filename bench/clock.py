"""Simulated clock of the bench: advances only when the world steps, never reads the wall clock."""

from __future__ import annotations

from estimator.errors import ConfigError


class SimClock:
    """Simulated time in seconds, advanced by the world at each physics step."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self._t_s = float(t0_s)
        self._steps = 0

    @property
    def t_s(self) -> float:
        """Current simulated time (s)."""
        return self._t_s

    @property
    def steps(self) -> int:
        """Number of advances since construction."""
        return self._steps

    def advance(self, dt_s: float) -> float:
        """Move time forward by ``dt_s`` (> 0) and return the new time."""
        if not dt_s > 0.0:
            raise ConfigError(f"SimClock.advance: dt_s={dt_s!r} must be > 0")
        self._steps += 1
        self._t_s += float(dt_s)
        return self._t_s

    def __repr__(self) -> str:
        return f"SimClock(t_s={self._t_s:.6f})"
