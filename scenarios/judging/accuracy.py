"""The paper's accuracy measures: the point error (equation 2) and the mesh measure (section 4.2).

The mesh measure triangulates the standing rover's scan in XY (Delaunay) and, for each point
measured while moving, takes the mesh height Z' at its (X, Y): the error is Z - Z'. Points
outside the region or outside the mesh (hidden from the LRF) are simply not measured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay, QhullError

from estimator.errors import NoEstimate
from estimator.geometry.region import PAPER_REGION, Region
from scenarios.judging.trifinder import TriFinder


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """z component of the cross product of (N,2) vectors."""
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def point_error(estimated: np.ndarray, true: np.ndarray) -> np.ndarray:
    """Equation 2: Euclidean distance (m) between estimated and true points, both (N,3)."""
    estimated = np.asarray(estimated, dtype=float)
    true = np.asarray(true, dtype=float)
    if estimated.shape != true.shape:
        raise ValueError(f"estimated {estimated.shape} and true {true.shape} differ in shape")
    return np.linalg.norm(estimated - true, axis=-1)


@dataclass(frozen=True)
class ErrorSummary:
    """Mean, standard deviation and maximum of errors (m), and how many there were."""

    mean: float
    std: float
    max: float
    n: int

    @classmethod
    def of(cls, errors: np.ndarray) -> ErrorSummary:
        """Summary of an error array (nan for an empty one)."""
        e = np.asarray(errors, dtype=float)
        if e.size == 0:
            return cls(float("nan"), float("nan"), float("nan"), 0)
        return cls(float(e.mean()), float(e.std()), float(e.max()), int(e.size))

    def as_mm(self) -> dict[str, float | int]:
        """The summary in millimetres, as a plain dict (for JSON)."""
        return {"mean_mm": self.mean * 1e3, "std_mm": self.std * 1e3, "max_mm": self.max * 1e3, "n": self.n}


def point_error_summary(estimated: np.ndarray, true: np.ndarray) -> ErrorSummary:
    """Mean/std/max of the equation-2 point error."""
    return ErrorSummary.of(point_error(estimated, true))


@dataclass(frozen=True, eq=False)
class MeshErrors:
    """Z - Z' of the measured points, their indices in the input, and the counts."""

    errors: np.ndarray
    index: np.ndarray
    n_total: int

    @property
    def n_measured(self) -> int:
        """How many points were inside the region and the mesh."""
        return len(self.errors)

    def summary(self) -> ErrorSummary:
        """Mean absolute error, its std and max (m)."""
        return ErrorSummary.of(np.abs(self.errors))

    @property
    def mean_signed(self) -> float:
        """Mean of Z - Z' (a systematic offset shows here)."""
        return float(self.errors.mean()) if self.n_measured else float("nan")


class MeshReference:
    """Triangle mesh (Delaunay in XY) of a reference scan, queried for its height Z'(X, Y)."""

    def __init__(self, triangulation: Delaunay, z: np.ndarray, region: Region) -> None:
        self.triangulation = triangulation
        self.z = z
        self.region = region
        self._finder = TriFinder(triangulation.points, triangulation.simplices)

    @classmethod
    def from_points(
        cls, standing_points: np.ndarray, region: Region = PAPER_REGION, margin_m: float = 0.1
    ) -> MeshReference:
        """Mesh of the reference points within the region grown by margin_m (edges stay meshed)."""
        pts = np.asarray(standing_points, dtype=float).reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)]
        pts = pts[region.expanded(margin_m).contains(pts)]
        if len(pts) < 3:
            raise NoEstimate(f"mesh reference needs at least 3 points in the region, got {len(pts)}")
        try:
            tri = Delaunay(pts[:, :2])
        except QhullError as exc:
            raise NoEstimate(f"mesh reference points are degenerate in XY: {exc}") from exc
        return cls(tri, pts[:, 2].copy(), region)

    def height(self, xy: np.ndarray) -> np.ndarray:
        """Mesh height Z' at (N,2) positions; nan outside the mesh."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        simplex = self._finder.find(xy)
        out = np.full(len(xy), np.nan)
        inside = simplex >= 0
        corners = self.triangulation.simplices[simplex[inside]]
        a, b, c = (self.triangulation.points[corners[:, i]] for i in range(3))
        p = xy[inside]
        area = _cross(b - a, c - a)
        wb = _cross(p - a, c - a) / area
        wc = _cross(b - a, p - a) / area
        z = self.z[corners]
        out[inside] = (1.0 - wb - wc) * z[:, 0] + wb * z[:, 1] + wc * z[:, 2]
        return out

    def mesh_errors(self, points: np.ndarray, region: Region | None = None) -> MeshErrors:
        """Z - Z'(X, Y) of every point inside the region (the reference's by default) and the mesh."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        candidates = np.flatnonzero(np.isfinite(pts).all(axis=1) & (region or self.region).contains(pts))
        z_ref = self.height(pts[candidates, :2])
        measured = np.isfinite(z_ref)
        index = candidates[measured]
        return MeshErrors(pts[index, 2] - z_ref[measured], index, len(pts))


def mesh_errors(reference: MeshReference, points: np.ndarray, region: Region | None = None) -> MeshErrors:
    """Function form of :meth:`MeshReference.mesh_errors`."""
    return reference.mesh_errors(points, region)
