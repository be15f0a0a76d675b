"""The device health panel on the real offscreen window: each device's state, last data age and errors,
the faults the onboard reported, wheels held, scanning, the plan's phase, and the last command with the
rover's reply; the essentials on the status line, in view whatever the tab."""

import socket

import pytest

from estimator.protocols.telemetry.examples import pkt
from gse.link.uplink import Uplink

KEY = bytes(range(32))


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.fixture
def window(open_window):
    clock = Clock()
    w = open_window(size=(1400, 900), clock=clock, redraw_hz=50)
    w.test_clock = clock
    return w


def rows(window):
    t = window.health_panel.table
    return {t.horizontalHeaderItem(c).text(): [t.item(r, c).text() for r in range(t.rowCount())]
            for c in range(t.columnCount())}


def status(t_s, **values):
    base = dict(boot_id=9, uptime_s=t_s, phase=2, wheels_stopped=0, scanning=1, lrf_age_s=0.01,
                amu_age_s=0.02, motors_age_s=0.02, busy_s=0.0)
    return pkt("status", t_s, **{**base, **values})


def test_each_device_with_its_state_age_and_errors_and_silence_shows(window, qtbot):
    window.feed(status(5.0))
    window.feed(pkt("device_health", 5.0, lrf_checksum_errors=4, can_bad_frames=2, can_frames=900,
                    faults=2, last_fault="amu_silent"))
    window.redraw()
    shown = rows(window)
    assert list(shown) == ["LRF", "AMU", "CAN adapter", "wheel motors"]
    assert shown["LRF"][:2] == ["OK", "0.0 s ago"] and shown["LRF"][2] == "checksum 4, lost 0"
    assert shown["CAN adapter"][2:] == ["bad 2 of 900", "0"]
    switches = window.health_panel.switches.text()
    assert "phase: reference" in switches and "scanning: ON" in switches and "wheels: free" in switches
    assert "faults: 2 (last: amu_silent)" in switches
    window.test_clock.t += 3.0                          # the rover goes quiet: every age keeps growing
    window.redraw()
    assert {name: row[:2] for name, row in rows(window).items()} == {
        name: ["SILENT", "3.0 s ago"] for name in ("LRF", "AMU", "CAN adapter", "wheel motors")}
    window.feed(status(9.0, amu_age_s=4.0, phase=4))    # the AMU alone is silent
    window.redraw()
    assert rows(window)["AMU"][0] == "SILENT" and rows(window)["LRF"][0] == "OK"
    assert "phase: moving" in window.health_panel.switches.text()
    window.feed(status(12.0, lrf_age_s=6.0, amu_age_s=6.0, motors_age_s=6.0, busy_s=6.0))
    window.redraw()                                     # one pass of 6 s: the onboard has not read its ports
    assert {row[0] for row in rows(window).values()} == {"UNREAD"}
    assert "onboard busy 6.0 s in one pass" in window.health_panel.switches.text()


def test_wheels_held_scanning_off_and_the_last_command_with_its_reply_in_any_tab(window, qtbot):
    rover = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rover.bind(("127.0.0.1", 0))
    try:
        window.uplink = Uplink(KEY, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=40)
        window.link.set_uplink(True, "test rover")
        window.tabs.setCurrentWidget(window.history)           # another tab: the status line says it
        window.send_command("stop_wheels")
        window.redraw()
        command = window.health_panel.command.text()
        assert command.startswith("last command: stop_wheels seq 40, sent ") and command.endswith(
            "Z: no reply yet")
        window.feed(pkt("command_reply", 6.0, command_apid=0x1C2, cmd_seq=40, accepted=1))
        window.feed(status(6.1, wheels_stopped=1, scanning=0))
        window.redraw()
        command = window.health_panel.command.text()
        assert command.startswith("last command: stop_wheels seq 40, sent ")
        assert ": ACCEPTED (onboard t=6.00 s, UTC " in command
        switches = window.health_panel.switches.text()
        assert "WHEELS HELD (stop_wheels)" in switches and "SCANNING OFF" in switches
        assert rows(window)["LRF"][0] == "OFF" and rows(window)["wheel motors"][0] == "HELD"
        assert window.status.text().endswith("| reference | WHEELS HELD | SCANNING OFF")
        window.send_command("new_reference")
        window.feed(pkt("command_reply", 6.2, command_apid=0x1C5, cmd_seq=41, accepted=0, reason=6,
                        detail="no new reference in phase moving"))
        window.redraw()
        assert window.status.text().endswith("| new_reference REJECTED (not_applicable)")
        command = window.health_panel.command.text()
        assert "REJECTED (not_applicable: no new reference in phase moving; onboard t=6.20 s" in command
    finally:
        rover.close()


def test_nothing_from_the_rover_yet_says_so(window):
    window.redraw()
    assert window.health_panel.table.columnCount() == 0
    assert window.health_panel.switches.text() == "no status from the rover yet"
