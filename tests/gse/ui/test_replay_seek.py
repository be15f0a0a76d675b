"""Replay seek on the real window, through the slider: every display shows the recording up to the new
time only, never what was shown from later in it (the risk box, the plots, the terrain, the verdict)."""

import pytest

from estimator.protocols.recording import TELEMETRY
from estimator.protocols.telemetry.examples import pkt
from gse.link.replay import Player
from gse.ui.replay import ReplayController
from tests.gse.recordings import synthetic_drive, write_recording

T0 = 99.0
"""Onboard time of the first packet (play time 0): a second of attitude only, as in a reference sweep."""


@pytest.fixture
def replay(open_window, tmp_path):
    first = [(T0 + 0.1 * i, TELEMETRY, pkt("attitude", T0 + 0.1 * i, seq=i)) for i in range(10)]
    items = first + synthetic_drive()
    window = open_window(size=(1000, 700))
    controller = ReplayController(window, Player.open(write_recording(tmp_path / "r.mcap", items)))
    return window, controller, items


def seek_with_slider(window, controller, t_s):
    controller.slider.setValue(int(t_s * 10))
    controller.slider.sliderReleased.emit()
    window.redraw()


def shown_points(window):
    plots = window.plots
    return sum(len(item.getData()[0] if item.getData()[0] is not None else ())
               for p in (plots.slip_plot, plots.travel_plot, plots.att_plot, plots.lines_plot)
               for item in p.listDataItems())


def test_seeking_back_shows_only_what_came_before_the_new_time(replay, qtbot):
    window, controller, items = replay
    controller.toggle()                                   # paused: only the slider moves the clock
    seek_with_slider(window, controller, 1e3)             # the slider's end: the whole drive
    assert controller.player.clock_s == pytest.approx(controller.player.duration_s)
    assert window.risk.state.text() == "STUCK" and window.scenarios.criteria.rowCount() == 1
    assert window.terrain.image.image is not None and window.alarms.table.rowCount() == 3
    seek_with_slider(window, controller, 0.0)             # back to the first packets: no state yet
    assert window.risk.state.text() == "NO DATA" and window.risk.trend.text() == ""
    assert window.terrain.image.image is None and window.scenarios.criteria.rowCount() == 0
    assert window.scenarios.verdict.text() == "no result" and window.alarms.table.rowCount() == 0
    assert shown_points(window) == 3                      # the first attitude packet: pitch, roll, tilt
    caution = next(t for t, _, data in items if data[:2] == b"\x09\x02") - T0     # apid 0x102: alarm_event
    seek_with_slider(window, controller, caution + 0.5)   # the caution has come, the warning not yet
    assert window.risk.state.text() == "CAUTION"
    assert [a.name for a in window.ground.alarms.shown()] == ["caution"]
    assert shown_points(window) > 0 and window.ground.store.latest_t_s() <= T0 + caution + 0.5
    controller.speed.setCurrentText("16x")
    controller.toggle()
    qtbot.waitUntil(lambda: controller.player.finished, timeout=30_000)
    controller.step()
    assert controller.player.clock_s == pytest.approx(controller.player.duration_s)  # never past the end
    assert controller.position.text().startswith(f"{controller.player.duration_s:.1f} / ")
