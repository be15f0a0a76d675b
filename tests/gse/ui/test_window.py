"""The real window, offscreen, driven with pytest-qt: packets in, alarms shown, ack, latch, shelve, stale."""

import numpy as np
import pytest
from PySide6 import QtCore

from estimator.protocols.telemetry.examples import pkt
from gse.link.uplink import Uplink
from gse.models.alarms import AlarmState


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def cells(window, row):
    t = window.alarms.table
    return [t.item(row, c).text() for c in range(t.columnCount())]


@pytest.fixture
def window(open_window):
    clock = Clock()
    w = open_window(size=(1200, 800), clock=clock, stale_after_s=2.0, redraw_hz=50)
    w.test_clock = clock
    return w


def test_an_alarm_appears_with_value_and_threshold_then_latches_until_acknowledged(window, qtbot):
    window.feed(pkt("estimator_state", 10.0, slip=0.2))
    window.feed(pkt("alarm_event", 10.4, alarm_id=3, level=1, value=0.314, threshold=0.3, sigma=0.021))
    row = cells(window, 0)
    assert row[:5] == ["CAUTION", "unacknowledged", "0.314", "0.300", "0.021"]
    assert row[5] == "10.40"
    window.feed(pkt("estimator_state", 12.0, slip=0.1, alarm_level=0))      # slip falls, the onboard clears
    qtbot.waitUntil(lambda: cells(window, 0)[1] == "returned-to-normal-unacknowledged", timeout=10_000)
    assert cells(window, 0)[6] == "1.6"                                     # persistence in onboard seconds
    window.alarms.select(1)
    qtbot.mouseClick(window.alarms.ack_button, QtCore.Qt.MouseButton.LeftButton)
    assert window.alarms.table.rowCount() == 0
    assert [e.event for e in window.ground.alarms.history.entries] == ["raised", "cleared", "acknowledged"]
    window.tabs.setCurrentWidget(window.history)
    qtbot.waitUntil(lambda: window.history.table.rowCount() == 3, timeout=10_000)


def test_acknowledge_all_is_sent_up_to_the_rover(window, qtbot):
    import socket
    rover = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rover.bind(("127.0.0.1", 0))
    rover.settimeout(2.0)
    window.uplink = Uplink(bytes(range(32)), f"127.0.0.1:{rover.getsockname()[1]}", first_seq=50)
    try:
        window.feed(pkt("alarm_event", 1.0, alarm_id=0, level=1, value=0.31, threshold=0.3))
        window.feed(pkt("alarm_event", 2.0, alarm_id=1, level=2, previous_level=1, value=0.52, threshold=0.5))
        qtbot.mouseClick(window.alarms.ack_all_button, QtCore.Qt.MouseButton.LeftButton)
        from estimator.protocols.telemetry import ALL_ALARMS, decode_command
        cmd = decode_command(rover.recvfrom(4096)[0], bytes(range(32)))
        assert (cmd.name, cmd["alarm_id"], cmd.cmd_seq) == ("ack_alarm", ALL_ALARMS, 50)
        assert {a.state for a in window.ground.alarms.shown()} == {AlarmState.ACKED, AlarmState.SUPPRESSED}
        window.feed(pkt("alarm_event", 3.0, alarm_id=2, level=3, previous_level=2, value=0.93, threshold=0.9))
        window.alarms.select(3)
        qtbot.mouseClick(window.alarms.ack_button, QtCore.Qt.MouseButton.LeftButton)
        cmd = decode_command(rover.recvfrom(4096)[0], bytes(range(32)))
        assert (cmd["alarm_id"], cmd.cmd_seq) == (2, 51)                    # the rover's own id of the alarm
    finally:
        rover.close()


def test_shelving_hides_the_alarm_until_its_expiry(window, qtbot):
    window.feed(pkt("alarm_event", 1.0, level=2, value=0.55, threshold=0.5))
    window.alarms.select(2)
    window.alarms.shelve_minutes.setValue(1.0)
    qtbot.mouseClick(window.alarms.shelve_button, QtCore.Qt.MouseButton.LeftButton)
    shelved = {a.level: a.state for a in window.ground.alarms.shown()}
    assert shelved[2] is AlarmState.SHELVED and shelved[1] is AlarmState.UNACK   # the caution shows again
    assert any(cells(window, r)[8] == "in 60 s" for r in range(window.alarms.table.rowCount()))
    window.test_clock.t += 61.0
    window.feed(pkt("device_health", 50.0))
    qtbot.waitUntil(lambda: window.ground.alarms.alarms[("slip", 2)].state is AlarmState.UNACK,
                    timeout=10_000)


def test_stale_flag_when_telemetry_stops_and_fresh_again(window, qtbot):
    window.feed(pkt("estimator_state", 1.0, slip=0.1))
    qtbot.waitUntil(lambda: window.alarms.stale.text() == "telemetry fresh", timeout=10_000)
    window.test_clock.t += 2.5
    qtbot.waitUntil(lambda: window.alarms.stale.text().startswith("STALE"), timeout=10_000)
    assert "STALE" in window.risk.state.text() and "STALE" in window.status.text()
    window.feed(pkt("estimator_state", 1.05, slip=0.1))
    qtbot.waitUntil(lambda: window.alarms.stale.text() == "telemetry fresh", timeout=10_000)


def test_bad_packets_are_counted_and_shown(window, qtbot):
    good = pkt("attitude", 1.0)
    for bad in (good[:10], b"\x0f\xffjunk-junk-junk", good[:-1]):
        window.feed(bad)
    window.feed(good)
    window.tabs.setCurrentWidget(window.link)
    qtbot.waitUntil(lambda: "rejected by reason" in window.link.reasons.text(), timeout=10_000)
    assert window.ground.counters.total_rejected == 3 and window.ground.counters.received["attitude"] == 1
    qtbot.waitUntil(lambda: "3 rejected" in window.status.text(), timeout=10_000)


def test_plots_follow_onboard_time_with_limit_lines_pause_and_hover(window, qtbot):
    for i in range(100):
        window.feed(pkt("estimator_state", 50.0 + 0.05 * i, slip=0.004 * i, slip_sigma=0.02,
                        travel_m=0.001 * i))
    def drawn(n):
        xs = window.plots.slip.getData()[0]
        return xs is not None and len(xs) == n
    qtbot.waitUntil(lambda: drawn(100), timeout=10_000)
    xs, _ = window.plots.slip.getData()
    assert xs[0] == pytest.approx(50.0) and xs[-1] == pytest.approx(54.95)
    assert [round(window.plots.limits[lvl].value(), 3) for lvl in (1, 2, 3)] == [0.3, 0.5, 0.9]
    assert "slip=0.2" in window.plots.hover["slip"].show_at(50.0 + 0.05 * 50)
    window.plots.set_paused(True)
    window.feed(pkt("estimator_state", 60.0, slip=0.5))
    qtbot.wait(100)
    assert len(window.plots.slip.getData()[0]) == 100
    window.plots.set_paused(False)
    # 60.0 s comes 5 s after the rest: drawn as a point of its own, the curve broken before it
    qtbot.waitUntil(lambda: np.isfinite(window.plots.slip.getData()[1]).sum() == 101, timeout=10_000)
    assert np.isnan(window.plots.slip.getData()[1][-2])


def test_a_scenario_result_loads_into_the_scenarios_panel(window, tmp_path):
    from tests.gse.models.test_results import run_result
    run_result(delay=1.4).write_json(tmp_path / "run")
    panel = window.scenarios
    panel.show_result(panel.open_result(tmp_path / "run"))
    assert panel.verdict.text().startswith("slip_ramp: FAIL")
    rows = [[panel.criteria.item(r, c).text() for c in range(3)] for r in range(panel.criteria.rowCount())]
    assert rows[1] == ["warning within 1 s", "1.4", "FAIL"] and rows[0][2] == "PASS"
    run_result(delay=0.7).write_json(tmp_path / "b")
    panel.show_comparison(panel.result, panel.open_result(tmp_path / "b"))
    assert panel.comparison.item(1, 5).text() == "-0.7"
    (tmp_path / "bad.json").write_text("{")
    assert panel.open_result(tmp_path / "bad.json") is None
    assert "cannot open result" in panel.log.toPlainText()
