"""The stuck-risk box right in every state, on the real offscreen window: the level's colour when stale
with the age beside it, the measured slip and the fitted trend apart, AT or ABOVE said rightly, one
duration per alarm (box and table), and a rover restart that starts a new session, never a mix."""

import pytest

from estimator.protocols.telemetry.examples import pkt
from gse.ui.theme import LEVEL_COLOURS, STALE_COLOUR


class Clock:
    def __init__(self):
        self.t = 500.0

    def __call__(self):
        return self.t


@pytest.fixture
def window(open_window):
    clock = Clock()
    w = open_window(size=(1400, 900), clock=clock, stale_after_s=2.0, redraw_hz=50)
    w.test_clock = clock
    return w


def table(window):
    t = window.alarms.table
    return {t.item(r, 0).text(): [t.item(r, c).text() for c in range(t.columnCount())]
            for r in range(t.rowCount())}


def drive(window, t0, t1, slip, level, step=0.05):
    n = round((t1 - t0) / step)
    for i in range(n + 1):
        s = slip(i / max(n, 1))
        window.feed(pkt("estimator_state", t0 + i * step, slip=s, slip_sigma=0.01, alarm_level=level))


def test_stale_keeps_the_level_colour_with_the_age_beside_it(window, qtbot):
    window.feed(pkt("alarm_event", 10.0, alarm_id=0, level=3, value=0.92, threshold=0.9))
    drive(window, 10.0, 11.0, lambda f: 0.93, 3)
    window.redraw()
    assert window.risk.state.text() == "STUCK" and not window.risk.age.isVisible()
    window.test_clock.t += 3.5
    window.redraw()
    style = window.risk.state.styleSheet()
    assert window.risk.state.text() == "STUCK  (STALE)"
    assert f"background:{LEVEL_COLOURS[3]}" in style and f"background:{STALE_COLOUR}" not in style
    assert window.risk.age.isVisible() and "for 3.5 s" in window.risk.age.text()


def test_the_measured_slip_and_the_fit_are_apart_and_above_is_above(window, qtbot):
    window.feed(pkt("alarm_event", 10.0, alarm_id=0, level=3, value=0.92, threshold=0.9))
    drive(window, 10.0, 13.0, lambda f: 0.92 + 0.08 * f, 3)          # rising to 1.0: the fit runs past it
    window.redraw()
    measured, trend = window.risk.measured.text(), window.risk.trend.text()
    assert measured.startswith("measured slip 1.000 +- 0.010 (onboard, t=13.00 s)")
    assert measured.endswith("ABOVE the stuck threshold 0.9")
    assert trend.startswith("fitted trend over 5 s: ") and "ABOVE the stuck threshold 0.9" in trend
    drive(window, 13.05, 14.0, lambda f: 0.9, 3)
    window.redraw()
    assert window.risk.measured.text().endswith("AT the stuck threshold 0.9")


def test_the_box_and_the_table_give_one_duration(window, qtbot):
    window.feed(pkt("alarm_event", 10.0, alarm_id=0, level=1, value=0.31, threshold=0.3))
    drive(window, 10.0, 12.0, lambda f: 0.35, 1)
    window.feed(pkt("scan_lines", 12.6) + pkt("status", 12.6))      # counters on the bus time, ahead
    window.redraw()
    assert "caution for 2.0 s (since onboard t=10.00 s)" in window.risk.since.text()
    assert table(window)["CAUTION"][6] == "2.0"


def session_one(window):
    window.feed(pkt("alarm_event", 10.0, alarm_id=0, level=1, value=0.31, threshold=0.3))
    drive(window, 10.0, 12.0, lambda f: 0.35 + 0.2 * f, 1)
    window.feed(pkt("alarm_event", 12.05, alarm_id=1, level=2, previous_level=1, value=0.52, threshold=0.5))
    drive(window, 12.05, 30.0, lambda f: 0.55, 2)
    window.redraw()
    assert "warning for 17.9 s" in window.risk.since.text()


def test_onboard_time_going_back_starts_a_new_session(window, qtbot):
    session_one(window)
    drive(window, 1.0, 3.0, lambda f: 0.1, 0)                      # the rover restarted: time from 1 s
    window.feed(pkt("alarm_event", 3.05, alarm_id=0, level=1, value=0.33, threshold=0.3))
    drive(window, 3.05, 4.85, lambda f: 0.33, 1)
    window.redraw()
    assert window.risk.state.text() == "CAUTION"
    assert "caution for 1.8 s (since onboard t=3.05 s)" in window.risk.since.text()   # not 19.9 s
    rows = table(window)
    assert list(rows) == ["CAUTION"] and rows["CAUTION"][5:8] == ["3.05", "1.8", "1"]
    assert window.risk.session.isVisible() and window.risk.session.text().startswith("SESSION 2 from")
    assert "onboard time went back from 30.00 to 1.00 s (estimator_state)" in window.risk.session.text()
    assert "session 2" in window.status.text()
    xs = window.plots.slip.getData()[0]
    assert xs.min() == pytest.approx(1.0) and xs.max() == pytest.approx(4.85)    # no point of session 1
    assert "measured slip 0.330" in window.risk.measured.text()
    history = [(e.event, e.note) for e in window.ground.alarms.history.entries]
    assert ("restart", "session 2: onboard time went back from 30.00 to 1.00 s (estimator_state)") in history
    assert history.count(("cleared", "rover restarted")) == 2


def test_a_new_boot_id_starts_a_new_session_though_time_goes_on(window, qtbot):
    window.feed(pkt("status", 5.0, boot_id=7))
    session_one(window)
    window.feed(pkt("status", 31.0, boot_id=8))
    drive(window, 31.0, 32.0, lambda f: 0.1, 0)
    window.redraw()
    assert window.risk.state.text() == "NONE" and table(window) == {}
    assert "new boot id 8 (was 7)" in window.risk.session.text()
