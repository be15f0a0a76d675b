"""Offscreen pyqtgraph images of the reproductions: bar charts, top views and bird's-eye projections.

Qt runs with QT_QPA_PLATFORM=offscreen (set before Qt is imported); pyqtgraph is imported on
first use only, so the reproductions import this module without starting Qt. The bird's-eye view
is an oblique 2-D projection in a PlotWidget (pyqtgraph.opengl needs an OpenGL context, which the
offscreen platform does not give here).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

IMAGE_SIZE = (1400, 700)
"""Width and height (px) of the exported images."""
_STATE: dict[str, Any] = {}


def offscreen_pyqtgraph() -> Any:
    """pyqtgraph, with an offscreen QApplication (created once)."""
    if "pg" not in _STATE:
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        import pyqtgraph as pg

        pg.setConfigOptions(antialias=True, background="w", foreground="k")
        _STATE["app"] = pg.mkQApp("rover-bench-plots")
        _STATE["pg"] = pg
    return _STATE["pg"]


def export_png(widget: Any, path: Path) -> Path:
    """Render a widget to a PNG file of IMAGE_SIZE."""
    offscreen_pyqtgraph()  # the QApplication must exist before rendering
    from pyqtgraph.exporters import ImageExporter

    widget.resize(*IMAGE_SIZE)
    widget.show()
    _STATE["app"].processEvents()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    scene_item = widget.scene() if hasattr(widget, "scene") else widget
    exporter = ImageExporter(scene_item)
    exporter.parameters()["width"] = IMAGE_SIZE[0]
    exporter.export(str(path))
    widget.close()
    return path


Series = dict[str, tuple[Sequence[float], Sequence[float]]]
"""Bar chart data: series name -> (values, stds), one value per group."""


def bar_chart_png(path: Path, groups: Sequence[str], series: Series, title: str, y_label: str) -> Path:
    """Grouped bars with error bars: series name -> (values, stds), one value per group."""
    pg = offscreen_pyqtgraph()
    widget = pg.PlotWidget(title=title)
    plot = widget.getPlotItem()
    plot.addLegend(offset=(-10, 10))
    n = len(series)
    width = 0.8 / max(n, 1)
    colours = ["#d62728", "#1f77b4", "#ff9896", "#aec7e8", "#2ca02c", "#98df8a"]
    for i, (name, (values, stds)) in enumerate(series.items()):
        x = np.arange(len(groups)) + (i - (n - 1) / 2) * width
        vals = np.asarray(values, dtype=float)
        plot.addItem(pg.BarGraphItem(x=x, height=vals, width=width * 0.9, brush=colours[i % len(colours)],
                                     name=name))
        err = np.nan_to_num(np.asarray(stds, dtype=float))
        if np.any(err > 0):
            plot.addItem(pg.ErrorBarItem(x=x, y=vals, top=err, bottom=np.minimum(err, vals),
                                         beam=width * 0.4))
    plot.getAxis("bottom").setTicks([list(enumerate(groups))])
    plot.setLabel("left", y_label)
    plot.showGrid(y=True, alpha=0.3)
    return export_png(widget, path)


def _colours(values: np.ndarray, lo: float, hi: float) -> list:
    """Viridis colours (QBrush) of values scaled to lo..hi."""
    pg = offscreen_pyqtgraph()
    cmap = pg.colormap.get("viridis")
    scaled = np.clip((values - lo) / (hi - lo if hi > lo else 1.0), 0.0, 1.0)
    return [pg.mkBrush(c) for c in cmap.map(scaled, mode="qcolor")]


def _subsample(n: int, limit: int, seed: int = 0) -> np.ndarray:
    """Indices of at most ``limit`` of ``n`` items (seeded)."""
    if n <= limit:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, limit, replace=False))


def panels_png(path: Path, title: str, panels: Sequence[dict], z_range: tuple[float, float],
               max_points: int = 25000) -> Path:
    """Plots side by side; each panel: title, points (N,2 screen) coloured by z, optional grey lines."""
    pg = offscreen_pyqtgraph()
    widget = pg.GraphicsLayoutWidget(title=title)
    widget.addLabel(title, colspan=len(panels))
    widget.nextRow()
    for panel in panels:
        plot = widget.addPlot(title=panel["title"])
        plot.setAspectLocked(True)
        for line in panel.get("lines", []):
            plot.plot(line[:, 0], line[:, 1], pen=pg.mkPen((150, 150, 150), width=1))
        xy, z = np.asarray(panel["xy"]), np.asarray(panel["z"])
        keep = _subsample(len(xy), max_points)
        if len(keep):
            plot.addItem(pg.ScatterPlotItem(x=xy[keep, 0], y=xy[keep, 1], size=3, pen=None,
                                            brush=_colours(z[keep], *z_range)))
        plot.setLabel("bottom", panel.get("x_label", "X (m)"))
        plot.setLabel("left", panel.get("y_label", "Y (m)"))
    return export_png(widget, path)


def oblique(points: np.ndarray, azimuth_deg: float = -35.0, elevation_deg: float = 35.0,
            z_scale: float = 3.0) -> np.ndarray:
    """Screen (N,2) of an oblique bird's-eye view of world points (N,3), heights exaggerated."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    x = pts[:, 0] * np.cos(az) - pts[:, 1] * np.sin(az)
    depth = pts[:, 0] * np.sin(az) + pts[:, 1] * np.cos(az)
    return np.column_stack([x, depth * np.sin(el) + z_scale * pts[:, 2] * np.cos(el)])
