"""Accumulated 3-D reconstruction of many scan lines in the start-level frame.

Compensated and uncompensated points are kept side by side (same count, same order), each
with its line index and device time; a crop keeps the points of one output inside a region.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimator.errors import ConfigError
from estimator.geometry.region import PAPER_REGION, Region

OUTPUTS = ("compensated", "uncompensated")
"""Names of the two point sets a reconstruction keeps."""


@dataclass(frozen=True, eq=False)
class PointSet:
    """Points (N,3) with the line index and device time of each."""

    points: np.ndarray
    line: np.ndarray
    t_s: np.ndarray

    def __len__(self) -> int:
        return len(self.points)


class Reconstruction:
    """Points of many lines, compensated and uncompensated, in the start-level frame."""

    def __init__(self, region: Region = PAPER_REGION) -> None:
        self.region = region
        self._chunks: dict[str, list[np.ndarray]] = {name: [] for name in (*OUTPUTS, "line", "t_s")}
        self._cache: dict[str, np.ndarray] | None = None
        self.n_lines = 0

    @property
    def n_points(self) -> int:
        """Number of accumulated points (per output)."""
        return sum(len(c) for c in self._chunks["line"])

    def add(
        self,
        compensated: np.ndarray,
        uncompensated: np.ndarray,
        t_s: float | np.ndarray,
        line: int | None = None,
    ) -> int:
        """Add one line's points (N,3) and (N,3); returns the line index used."""
        comp = np.asarray(compensated, dtype=float).reshape(-1, 3)
        unc = np.asarray(uncompensated, dtype=float).reshape(-1, 3)
        if comp.shape != unc.shape:
            raise ValueError(f"compensated {comp.shape} and uncompensated {unc.shape} differ in shape")
        index = self.n_lines if line is None else int(line)
        self._chunks["compensated"].append(comp)
        self._chunks["uncompensated"].append(unc)
        self._chunks["line"].append(np.full(len(comp), index, dtype=np.int64))
        self._chunks["t_s"].append(np.broadcast_to(np.asarray(t_s, dtype=float), (len(comp),)).copy())
        self.n_lines += 1
        self._cache = None
        return index

    def to_arrays(self) -> dict[str, np.ndarray]:
        """All points as numpy arrays: compensated, uncompensated (N,3), line (N,), t_s (N,)."""
        if self._cache is None:
            empty = {"compensated": np.empty((0, 3)), "uncompensated": np.empty((0, 3)),
                     "line": np.empty(0, np.int64), "t_s": np.empty(0)}
            self._cache = {
                k: np.concatenate(v) if v else empty[k] for k, v in self._chunks.items()
            }
            if len(self._chunks["line"]) > 1:  # keep one chunk: later calls stay cheap
                self._chunks = {k: [a] for k, a in self._cache.items()}
        return dict(self._cache)

    def points(self, output: str = "compensated") -> PointSet:
        """All points of one output."""
        arrays = self.to_arrays()
        return PointSet(arrays[_check_output(output)], arrays["line"], arrays["t_s"])

    def crop(self, output: str = "compensated", region: Region | None = None) -> PointSet:
        """Points of one output whose X, Y lie in the region (the reconstruction's by default)."""
        full = self.points(output)
        mask = (region or self.region).contains(full.points)
        return PointSet(full.points[mask], full.line[mask], full.t_s[mask])

    def save_npz(self, path: str) -> None:
        """Write all arrays to a .npz file."""
        np.savez_compressed(path, allow_pickle=True, **self.to_arrays())


def _check_output(output: str) -> str:
    """Validate an output name."""
    if output not in OUTPUTS:
        raise ConfigError(f"reconstruction output {output!r} is unknown; valid: {list(OUTPUTS)}")
    return output
