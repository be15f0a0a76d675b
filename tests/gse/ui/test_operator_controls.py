"""Operator controls on the real offscreen window: Stop wheels and New reference scan ask for a second
click (arm, then send), and A / Shift+A acknowledge the selected alarms / all of them."""


import pytest
from PySide6 import QtCore

from estimator.protocols.telemetry import ALL_ALARMS, decode_command
from estimator.protocols.telemetry.examples import pkt
from gse.link.uplink import Uplink
from tests.gse.ui.conftest import KEY


@pytest.fixture
def window(open_window, rover):
    w = open_window(size=(1400, 900), clock=lambda: 0.0, redraw_hz=50)
    w.uplink = Uplink(KEY, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=70)
    w.link.set_uplink(True, "test rover")
    return w


def click(qtbot, button):
    qtbot.mouseClick(button, QtCore.Qt.MouseButton.LeftButton)


@pytest.mark.parametrize(("label", "command"), [("Stop wheels", "stop_wheels"),
                                                ("New reference scan", "new_reference")])
def test_a_command_that_stops_or_rebuilds_is_sent_on_the_second_click(window, rover, qtbot, label, command):
    button = window.link.buttons[label]
    click(qtbot, button)
    assert window.ground.commands.sent == [] and button.text() == f"CONFIRM {label.lower()}"
    click(qtbot, button)
    cmd = decode_command(rover.recvfrom(4096)[0], KEY)
    assert cmd.name == command and [c["command"] for c in window.ground.commands.sent] == [command]
    assert button.text() == label


def test_an_armed_button_disarms_and_other_commands_go_at_once(window, rover, qtbot):
    stop = window.link.buttons["Stop wheels"]
    click(qtbot, stop)
    window.link.disarm()                                  # the 5 s passed without the second click
    assert stop.text() == "Stop wheels"
    click(qtbot, stop)                                    # arms again, sends nothing
    assert window.ground.commands.sent == []
    click(qtbot, window.link.buttons["Resume"])           # a harmless command: at once, and disarms
    assert decode_command(rover.recvfrom(4096)[0], KEY).name == "resume" and stop.text() == "Stop wheels"


def test_a_and_shift_a_acknowledge(window, rover, qtbot):
    window.activateWindow()
    qtbot.waitUntil(lambda: window.isActiveWindow(), timeout=5000)
    window.feed(pkt("alarm_event", 1.0, alarm_id=0, level=1, value=0.31, threshold=0.3))
    window.feed(pkt("alarm_event", 2.0, alarm_id=1, level=2, previous_level=1, value=0.52, threshold=0.5))
    window.alarms.select(2)
    qtbot.keyClick(window.alarms.table, QtCore.Qt.Key.Key_A)
    assert decode_command(rover.recvfrom(4096)[0], KEY)["alarm_id"] == 1
    qtbot.keyClick(window.alarms.table, QtCore.Qt.Key.Key_A, QtCore.Qt.KeyboardModifier.ShiftModifier)
    qtbot.keyClick(window.alarms.table, QtCore.Qt.Key.Key_Shift)    # Shift up again for the tests after
    assert decode_command(rover.recvfrom(4096)[0], KEY)["alarm_id"] == ALL_ALARMS
    assert all(a.acked for a in window.ground.alarms.shown())
