"""Colours and pens of the tool, one place: the stuck-risk levels and the bench-only style."""

from __future__ import annotations

import pyqtgraph as pg
from PySide6 import QtCore

LEVEL_COLOURS = {0: "#2e8b57", 1: "#d4ac0d", 2: "#e67e22", 3: "#c0392b"}
"""none green, caution yellow, warning orange, stuck red."""
STALE_COLOUR = "#7f8c8d"


def pen(colour: str, width: float = 1.0, dash: bool = False) -> pg.QtGui.QPen:
    """A cosmetic pen."""
    style = QtCore.Qt.PenStyle.DashLine if dash else QtCore.Qt.PenStyle.SolidLine
    return pg.mkPen(colour, width=width, style=style)


BENCH_PEN = pg.mkPen("#7f8c8d", width=1.5, style=QtCore.Qt.PenStyle.DotLine)
"""Bench-only data (the simulator's truth) is drawn dotted grey and labelled [bench]."""
