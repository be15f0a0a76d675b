"""Acknowledgements reach the right alarm: ack, ack-all and shelve act on the current occurrence; an
acknowledged alarm under suppression (or on the shelf) still says it was acknowledged."""


import pytest
from PySide6 import QtCore

from estimator.protocols.telemetry import decode_command
from estimator.protocols.telemetry.examples import pkt
from gse.link.uplink import Uplink
from gse.models.alarms import AlarmState
from tests.gse.ui.conftest import KEY


@pytest.fixture
def window(open_window, rover):
    w = open_window(size=(1400, 900), clock=lambda: 0.0, redraw_hz=50)
    w.uplink = Uplink(KEY, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=10)
    return w


def acked_id(rover) -> int:
    cmd = decode_command(rover.recvfrom(4096)[0], KEY)
    assert cmd.name == "ack_alarm"
    return int(cmd["alarm_id"])


def state_cell(window, level):
    table = window.alarms.table
    row = window.alarms.keys.index(("slip", level))
    return table.item(row, 1).text()


def click(qtbot, button):
    qtbot.mouseClick(button, QtCore.Qt.MouseButton.LeftButton)


def test_the_ack_of_a_re_raised_alarm_names_its_current_occurrence(window, rover, qtbot):
    window.feed(pkt("alarm_event", 1.0, alarm_id=0, level=1, value=0.31, threshold=0.3))
    window.feed(pkt("alarm_event", 2.0, alarm_id=1, level=0, previous_level=1, value=0.2, threshold=0.25))
    window.alarms.select(1)
    click(qtbot, window.alarms.ack_button)                   # returned to normal and acknowledged: gone
    assert acked_id(rover) == 0 and window.alarms.table.rowCount() == 0
    window.feed(pkt("alarm_event", 3.0, alarm_id=2, level=1, value=0.33, threshold=0.3))
    window.alarms.select(1)
    click(qtbot, window.alarms.ack_button)
    assert acked_id(rover) == 2                               # not 0, the first occurrence's
    assert window.ground.alarms.current(("slip", 1)).rover_id == 2


def test_a_latched_alarm_raised_again_is_acknowledged_with_its_new_id(window, rover, qtbot):
    window.feed(pkt("alarm_event", 1.0, alarm_id=0, level=1, value=0.31, threshold=0.3))
    window.feed(pkt("alarm_event", 2.0, alarm_id=1, level=0, previous_level=1, value=0.2, threshold=0.25))
    window.feed(pkt("alarm_event", 3.0, alarm_id=2, level=1, value=0.34, threshold=0.3))  # latched, again
    window.alarms.select(1)
    click(qtbot, window.alarms.ack_button)
    assert acked_id(rover) == 2


def test_acknowledged_and_suppressed_are_shown_apart(window, rover, qtbot):
    window.feed(pkt("alarm_event", 1.0, alarm_id=0, level=1, value=0.31, threshold=0.3))
    window.alarms.select(1)
    click(qtbot, window.alarms.ack_button)
    assert acked_id(rover) == 0
    window.feed(pkt("alarm_event", 2.0, alarm_id=1, level=2, previous_level=1, value=0.52, threshold=0.5))
    caution = window.ground.alarms.alarms[("slip", 1)]
    assert caution.state is AlarmState.SUPPRESSED and caution.acked
    assert state_cell(window, 1) == "suppressed, acknowledged"
    assert state_cell(window, 2) == "unacknowledged"
    click(qtbot, window.alarms.ack_all_button)
    assert state_cell(window, 2) == "acknowledged"
    window.alarms.select(2)
    click(qtbot, window.alarms.shelve_button)
    assert state_cell(window, 2) == "shelved, acknowledged"


def test_shelving_acts_on_the_current_occurrence(window, rover, qtbot):
    window.feed(pkt("alarm_event", 1.0, alarm_id=0, level=2, value=0.52, threshold=0.5))
    window.feed(pkt("alarm_event", 2.0, alarm_id=1, level=0, previous_level=2, value=0.1, threshold=0.45))
    click(qtbot, window.alarms.ack_all_button)
    window.feed(pkt("alarm_event", 3.0, alarm_id=2, level=2, value=0.55, threshold=0.5))
    window.alarms.select(2)
    click(qtbot, window.alarms.shelve_button)
    shelved = [e for e in window.ground.alarms.history.entries if e.event == "shelved"]
    current = window.ground.alarms.current(("slip", 2))
    assert current.rover_id == 2 and current.shelved_until_s is not None
    assert [e.occurrence for e in shelved] == [current.occurrence]
