"""The live plots break a curve where the onboard sent nothing for more than a second of its time (a new
reference sweep, a silent link) instead of drawing a straight line from the last value to the next."""

import numpy as np
import pytest

from estimator.protocols.telemetry.examples import pkt
from gse.ui.plots import MAX_LINE_GAP_S


@pytest.fixture
def window(open_window):
    return open_window(clock=lambda: 0.0, stale_after_s=1e6)


def drawn_between(curve, lo, hi):
    """The finite points of a curve strictly between two onboard times."""
    x, y = curve.getData()
    inside = (x > lo) & (x < hi)
    return int(np.count_nonzero(np.isfinite(y[inside])))


def test_a_gap_in_the_onboard_time_breaks_the_curves(window):
    window.plots.span.setCurrentText("all")
    for i in range(20):                                   # 10.00-10.95 s: stuck
        t = 10.0 + 0.05 * i
        window.feed(pkt("estimator_state", t, seq=i, line_index=i, slip=1.0, filter_travel_m=0.4))
        window.feed(pkt("attitude", t, seq=i, tilt_rad=0.6))
    for i in range(20):                                   # 20.00-20.95 s: a new reference, slip 0
        t = 20.0 + 0.05 * i
        window.feed(pkt("estimator_state", t, seq=20 + i, line_index=i, slip=0.0, filter_travel_m=0.0))
        window.feed(pkt("attitude", t, seq=20 + i, tilt_rad=1.5))
    window.redraw()
    p = window.plots
    for curve in (p.slip, p.travel, p.tilt, p.pitch):
        assert drawn_between(curve, 10.96, 19.99) == 0, curve.name()
        x, y = curve.getData()
        assert np.isnan(y[(x > 10.95) & (x < 20.0)]).all() and len(x[(x > 10.95) & (x < 20.0)]) == 2
        assert drawn_between(curve, 9.99, 10.96) == 20 and drawn_between(curve, 19.99, 21.0) == 20
    for i in range(5):                                    # samples closer than the limit stay joined
        t = 21.0 + MAX_LINE_GAP_S * 0.9 * (i + 1)
        window.feed(pkt("estimator_state", t, seq=40 + i, line_index=20 + i))
    window.redraw()
    x, y = p.slip.getData()
    assert np.isfinite(y[x > 20.9]).all()


def test_the_limit_line_labels_are_clear_of_the_legend(window, qtbot):
    window.resize(1400, 900)
    for i in range(40):
        window.feed(pkt("estimator_state", 10.0 + 0.05 * i, seq=i, line_index=i, slip=0.02 * i))
    window.redraw()
    qtbot.wait(50)
    legend = window.plots.slip_plot.legend.sceneBoundingRect()
    for level, line in window.plots.limits.items():
        label = line.label.sceneBoundingRect()
        assert label.width() > 0 and not label.intersects(legend), (level, label, legend)
