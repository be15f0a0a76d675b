"""The terrain model (plain Python + numpy): reconstruction tiles as one height map, track, latest line.

The height map spans at most the interface document's extent (tile indices within +-TILE_INDEX_LIMIT:
64 x 64 tiles, 1024 x 1024 cells); a tile outside it, or of a cell size outside CELL_M_RANGE, is
refused (ValueError), so no packet sizes the map by the spread of its indices.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from estimator.protocols.telemetry.definitions import CELL_M_RANGE, TILE_INDEX_LIMIT

MISSING = -32768
"""int16 code of an empty cell or unused point (the telemetry document's MISSING_I16)."""


@dataclass
class TerrainModel:
    """Tiles by (ix, iy) in metres, the rover's estimated track, and the latest scan line."""

    cells: int = 16
    max_track: int = 100_000
    tiles: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)
    cell_m: float = math.nan
    track: list[tuple[float, float]] = field(default_factory=list)
    profile: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    version: int = 0
    tiles_version: int = 0
    """Counts the changes of the tiles alone (a view re-renders the height map only when it moved)."""
    track_resets: int = 0
    """Counts the times the track lost points (cleared, or its oldest half dropped at ``max_track``)."""
    _map: tuple[np.ndarray, tuple[int, int, int, int]] | None = field(default=None, repr=False)
    """The height map composed so far and its tile extent (ix0, iy0, ix1, iy1): a new tile inside the
    extent is written into it, one outside it composes the map again."""

    def add_tile(self, ix: int, iy: int, cell_m: float, heights_mm: Sequence[int]) -> None:
        """One tile (row-major, x fastest); a tile of another cell size than the first is refused."""
        if not (math.isfinite(cell_m) and 0 < cell_m <= CELL_M_RANGE[1]):
            raise ValueError(f"tile ({ix}, {iy}) cell_m={cell_m!r}: must be a number in "
                             f"(0, {CELL_M_RANGE[1]}]")
        if not all(-TILE_INDEX_LIMIT <= int(i) < TILE_INDEX_LIMIT for i in (ix, iy)):
            raise ValueError(f"tile ({ix}, {iy}): outside the map's extent, tile indices "
                             f"{-TILE_INDEX_LIMIT}..{TILE_INDEX_LIMIT - 1}")
        if math.isnan(self.cell_m):
            self.cell_m = cell_m
        elif not math.isclose(cell_m, self.cell_m, rel_tol=1e-6):
            raise ValueError(f"tile ({ix}, {iy}) cell_m={cell_m}: the map's cells are {self.cell_m} m")
        grid = np.asarray(heights_mm, dtype=float)
        if grid.size != self.cells * self.cells:
            raise ValueError(f"tile ({ix}, {iy}): {grid.size} heights, must be {self.cells * self.cells}")
        grid = grid.reshape(self.cells, self.cells)
        grid[grid == MISSING] = np.nan
        key = (int(ix), int(iy))
        self.tiles[key] = grid / 1000.0
        self._put(key)
        self.version += 1
        self.tiles_version += 1

    def _put(self, key: tuple[int, int]) -> None:
        """Write one tile into the composed map, or drop the map when the tile lies outside its extent."""
        if self._map is None:
            return
        grid, (ix0, iy0, ix1, iy1) = self._map
        ix, iy = key
        if not (ix0 <= ix <= ix1 and iy0 <= iy <= iy1):
            self._map = None
            return
        r, c = (iy - iy0) * self.cells, (ix - ix0) * self.cells
        grid[r:r + self.cells, c:c + self.cells] = self.tiles[key]

    def add_position(self, x_m: float, y_m: float) -> None:
        """The rover's estimated position (track point), if finite."""
        if math.isfinite(x_m) and math.isfinite(y_m):
            self.track.append((x_m, y_m))
            if len(self.track) > self.max_track:
                del self.track[: self.max_track // 2]
                self.track_resets += 1
            self.version += 1

    def set_profile(self, n_points: int, x_mm: Sequence[int], y_mm: Sequence[int],
                    z_mm: Sequence[int]) -> None:
        """The latest scan line (its first n_points points, missing ones dropped), in metres."""
        pts = np.array([x_mm, y_mm, z_mm], dtype=float).T[: max(0, int(n_points))]
        pts = pts[np.all(pts != MISSING, axis=1)]
        self.profile = pts / 1000.0
        self.version += 1

    def height_map(self) -> tuple[np.ndarray, tuple[float, float, float, float]] | None:
        """(Z grid [iy, ix] in m, NaN where empty; extent x0, y0, width, height in m); None if no tiles.
        The grid is the model's own, kept up to date tile by tile: read it, do not modify it."""
        if not self.tiles:
            return None
        if self._map is None:
            self._map = self._compose()
        grid, (ix0, iy0, _, _) = self._map
        ny, nx = grid.shape
        size = self.cells * self.cell_m
        return grid, (ix0 * size, iy0 * size, nx * self.cell_m, ny * self.cell_m)

    def _compose(self) -> tuple[np.ndarray, tuple[int, int, int, int]]:
        """Every tile into a new map spanning their extent."""
        ixs = [k[0] for k in self.tiles]
        iys = [k[1] for k in self.tiles]
        ix0, iy0, ix1, iy1 = min(ixs), min(iys), max(ixs), max(iys)
        grid = np.full(((iy1 - iy0 + 1) * self.cells, (ix1 - ix0 + 1) * self.cells), np.nan)
        for (ix, iy), tile in self.tiles.items():
            r, c = (iy - iy0) * self.cells, (ix - ix0) * self.cells
            grid[r:r + self.cells, c:c + self.cells] = tile
        return grid, (ix0, iy0, ix1, iy1)

    def clear(self) -> None:
        """Forget tiles, track and profile."""
        self.tiles.clear()
        self._map = None
        self.track.clear()
        self.track_resets += 1
        self.profile = np.empty((0, 3))
        self.cell_m = math.nan
        self.version += 1
        self.tiles_version += 1
