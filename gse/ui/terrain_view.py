"""The terrain view: the reconstruction as a height map coloured by Z (as the paper's Figure 7), the rover's
estimated position, its track and the latest scan line."""

from __future__ import annotations

import math

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from gse.models.terrain import TerrainModel

LEVEL_SAMPLE = 65536
"""The colour levels (the 2nd and 98th percentiles of Z) are taken over at most about this many of the
map's cells, evenly strided (a 1024 x 1024 map's exact percentiles cost more than its painting)."""
MAP_PERIOD_S = 1.0
"""The terrain view is redrawn at most once a second of the operator's clock (the map grows at the rover's
pace; painting it at every redraw was a fifth of the tool's drawing at a high packet rate)."""
LEVEL_STEP = 0.02
"""The colour levels move when a percentile moved by more than this fraction of their span (each move
redraws the colour bar's axis; a new tile moves them a little)."""


class TerrainView(QtWidgets.QWidget):
    """A top view (X right, Y forward) with a Z colour bar."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.view = pg.GraphicsLayoutWidget()
        self.plot = self.view.addPlot(title="reconstruction: Z (m), rover track, latest line")
        self.plot.setAspectLocked(True)
        self.plot.setLabel("bottom", "X", units="m")
        self.plot.setLabel("left", "Y", units="m")
        self.image = pg.ImageItem(axisOrder="row-major")
        self.plot.addItem(self.image)
        self.cmap = pg.colormap.get("turbo")
        self.bar = pg.ColorBarItem(values=(-0.05, 0.05), colorMap=self.cmap, label="Z (m)", interactive=False)
        self.bar.setImageItem(self.image, insert_in=self.plot)
        self.track = self.plot.plot(pen=pg.mkPen("k", width=1.5), name="track")
        self.profile = pg.ScatterPlotItem(size=3, brush=pg.mkBrush("w"), pen=pg.mkPen("k", width=0.5))
        self.plot.addItem(self.profile)
        self.rover = pg.ScatterPlotItem(size=14, symbol="t1", brush=pg.mkBrush("#ff00ff"), pen=pg.mkPen("k"))
        self.plot.addItem(self.rover)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.view)
        self._version = self._tiles_version = -1
        self._drawn_s = -math.inf
        self._track = np.empty((0, 2))
        self._track_from: tuple[int, int] = (-1, -1)
        """(the model's id, its track_resets) the points in ``_track`` were read from."""
        self.z_range: tuple[float, float] | None = None

    def forget(self) -> None:
        """Redraw at the next refresh whatever the version (a new model: a replay sought back)."""
        self._version = self._tiles_version = -1
        self._drawn_s = -math.inf
        self._track_from = (-1, -1)
        self.z_range = None

    def refresh(self, terrain: TerrainModel, now_s: float | None = None) -> None:
        """Redraw what changed of the terrain model: the height map only when a tile came, the track by its
        new points; with ``now_s`` (the operator's clock), at most once every ``MAP_PERIOD_S``."""
        if terrain.version == self._version:
            return
        if now_s is not None:
            if 0.0 <= now_s - self._drawn_s < MAP_PERIOD_S:
                return                    # what changed is drawn at the first redraw after the period
            if terrain.tiles or terrain.track or len(terrain.profile):
                self._drawn_s = now_s     # the period runs from the first drawing with something in it
        self._version = terrain.version
        if terrain.tiles_version != self._tiles_version:
            self._tiles_version = terrain.tiles_version
            self._show_map(terrain)
        xy = self._track_of(terrain)
        self.track.setData(xy[:, 0], xy[:, 1])
        self.rover.setData(xy[-1:, 0], xy[-1:, 1])
        self.profile.setData(terrain.profile[:, 0], terrain.profile[:, 1])
        # the auto range settles when painting starts; a range that moves then paints the view twice (as
        # the plots, gse/ui/plots.py): settled here, it is painted once
        self.view.scene().prepareForPaint()

    def _show_map(self, terrain: TerrainModel) -> None:
        hm = terrain.height_map()
        if hm is None:
            self.image.clear()
            return
        grid, (x0, y0, w, h) = hm
        finite = grid[np.isfinite(grid)]
        if finite.size:
            stride = max(1, finite.size // LEVEL_SAMPLE)      # a large map's colour levels from a sample
            lo, hi = np.percentile(finite[::stride], [2, 98])
            hi = hi if hi > lo else lo + 1e-3
            if self.z_range is None or max(abs(lo - self.z_range[0]), abs(hi - self.z_range[1])) > (
                    LEVEL_STEP * (self.z_range[1] - self.z_range[0])):
                self.z_range = (float(lo), float(hi))
                self.bar.setLevels(self.z_range)
            self.image.setImage(grid.copy(), levels=self.z_range)      # the model's grid changes in place
            self.image.setRect(QtCore.QRectF(x0, y0, w, h))

    def _track_of(self, terrain: TerrainModel) -> np.ndarray:
        """The track as an (n, 2) array: only its new points converted (it grows at the attitude rate)."""
        track, source = terrain.track, (id(terrain), terrain.track_resets)
        if source != self._track_from or len(track) < len(self._track):
            self._track_from, self._track = source, np.empty((0, 2))
        new = track[len(self._track):]
        if new:
            self._track = np.concatenate((self._track, np.asarray(new, dtype=float).reshape(-1, 2)))
        return self._track
