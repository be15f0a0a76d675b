"""The rectangular XY region over which results are shown and measured (paper: X -1.3..0.8, Y 1..3 m)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimator.validation import Problem, Validated, number


@dataclass(frozen=True)
class Region(Validated):
    """Axis-aligned XY rectangle in metres (bounds inclusive)."""

    x_min: float = number(-1.3, doc="west edge (m)")
    x_max: float = number(0.8, doc="east edge (m)")
    y_min: float = number(1.0, doc="near edge (m)")
    y_max: float = number(3.0, doc="far edge (m)")

    @staticmethod
    def relations(values: Mapping[str, Any]) -> list[Problem]:
        """Each minimum lies below its maximum."""
        return [(f"{axis}_max", f"{values[f'{axis}_max']!r} is not allowed; allowed: above "
                                f"{axis}_min ({values[f'{axis}_min']!r})")
                for axis in ("x", "y") if not values[f"{axis}_min"] < values[f"{axis}_max"]]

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
