"""The terrain view: the reconstruction as a height map coloured by Z (as the paper's Figure 7), the rover's
estimated position, its track and the latest scan line."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from gse.models.terrain import TerrainModel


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
        self._version = -1
        self.z_range: tuple[float, float] | None = None

    def forget(self) -> None:
        """Redraw at the next refresh whatever the version (a new model: a replay sought back)."""
        self._version = -1

    def refresh(self, terrain: TerrainModel) -> None:
        """Redraw when the terrain model changed."""
        if terrain.version == self._version:
            return
        self._version = terrain.version
        hm = terrain.height_map()
        if hm is None:
            self.image.clear()
        else:
            grid, (x0, y0, w, h) = hm
            finite = grid[np.isfinite(grid)]
            if finite.size:
                lo, hi = np.percentile(finite, [2, 98])
                hi = hi if hi > lo else lo + 1e-3
                self.z_range = (float(lo), float(hi))
                self.bar.setLevels((lo, hi))
                self.image.setImage(np.where(np.isfinite(grid), grid, np.nan), levels=(lo, hi))
                self.image.setRect(QtCore.QRectF(x0, y0, w, h))
        xy = np.asarray(terrain.track, dtype=float).reshape(-1, 2)
        self.track.setData(xy[:, 0], xy[:, 1])
        self.rover.setData(xy[-1:, 0], xy[-1:, 1])
        self.profile.setData(terrain.profile[:, 0], terrain.profile[:, 1])
