"""A redraw paints the live plots and the terrain itself, each once, so its measured time (which sets
the next redraw's delay) holds the painting, and nothing is left for a second paint afterwards."""

import pytest
from PySide6 import QtCore

from estimator.protocols.telemetry.examples import pkt


class PaintCounter(QtCore.QObject):
    """Counts the paint events a widget receives."""

    def __init__(self, widget):
        super().__init__()
        self.n = 0
        widget.installEventFilter(self)

    def eventFilter(self, obj, event):  # noqa: N802 (Qt's name)
        if event.type() == QtCore.QEvent.Type.Paint:
            self.n += 1
        return False


@pytest.fixture
def window(open_window, qtbot):
    w = open_window(size=(1200, 800), stale_after_s=1e6, redraw_hz=1)
    qtbot.waitExposed(w)
    w.timer.stop()
    return w


def test_each_redraw_paints_the_plots_and_the_terrain_once_and_within_itself(window, qtbot):
    app = QtCore.QCoreApplication.instance()
    plots, terrain = PaintCounter(window.plots.view.viewport()), PaintCounter(window.terrain.view.viewport())
    inside, after = [], []
    for k in range(6):
        for i in range(40):                      # a scrolling window: the x and y ranges move each time
            t = 100.0 + 0.05 * (40 * k + i)
            window.feed_many([pkt("estimator_state", t, slip=0.01 * i, travel_m=0.01 * (40 * k + i)),
                              pkt("attitude", t, pitch_rad=0.001 * i, y_m=0.002 * (40 * k + i)),
                              pkt("scan_lines", t, received=40 * k + i, accepted=40 * k + i)])
        window.feed(pkt("reconstruction_tile", 100.0, tile_ix=k, heights_mm=[10 * k] * 256))
        p0, t0 = plots.n, terrain.n
        window.redraw()
        window.timer.stop()
        inside.append((plots.n - p0, terrain.n - t0))
        p1, t1 = plots.n, terrain.n
        for _ in range(5):
            app.processEvents()
        after.append((plots.n - p1, terrain.n - t1))
    assert [plots for plots, _ in inside[1:]] == [1] * 5, inside
    assert inside[0][1] == 1 and all(terrain <= 1 for _, terrain in inside), inside   # once a second at most
    assert after[1:] == [(0, 0)] * 5, after      # neither the plots nor the terrain painted a second time
    xs = window.plots.slip.getData()[0]
    assert len(xs) == 240 and xs[-1] == pytest.approx(100.0 + 0.05 * 239)
