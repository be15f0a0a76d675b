"""The rectangular XY region over which results are shown and measured (paper: X -1.3..0.8, Y 1..3 m)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimator.errors import ConfigError


@dataclass(frozen=True)
class Region:
    """Axis-aligned XY rectangle in metres (bounds inclusive)."""

    x_min: float = -1.3
    x_max: float = 0.8
    y_min: float = 1.0
    y_max: float = 3.0

    def __post_init__(self) -> None:
        for name in ("x_min", "x_max", "y_min", "y_max"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ConfigError(f"Region.{name}={value!r}: must be a finite number of metres")
        if self.x_min >= self.x_max:
            raise ConfigError(f"Region.x_min={self.x_min} must be below x_max={self.x_max}")
        if self.y_min >= self.y_max:
            raise ConfigError(f"Region.y_min={self.y_min} must be below y_max={self.y_max}")

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask of the (N,2+) points whose X and Y lie in the region."""
        points = np.asarray(points, dtype=float)
        x, y = points[:, 0], points[:, 1]
        return (x >= self.x_min) & (x <= self.x_max) & (y >= self.y_min) & (y <= self.y_max)

    def expanded(self, margin_m: float) -> Region:
        """The region grown by ``margin_m`` on every side."""
        return Region(
            self.x_min - margin_m, self.x_max + margin_m, self.y_min - margin_m, self.y_max + margin_m
        )


PAPER_REGION = Region()
"""The region of the paper's figures and tables."""
