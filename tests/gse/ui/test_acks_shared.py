"""Two tools on one downlink agree on acknowledgements: what the rover holds acknowledged (its alarm_acks
packet) shows as acknowledged in every window, with the history saying where it came from; a recording
without alarm_acks (older than the packet) replays as before."""

import pytest

from estimator.protocols.telemetry import ack_fields, decode_command
from estimator.protocols.telemetry.examples import pkt
from gse.link.uplink import Uplink
from gse.models.alarms import ON_ROVER, AlarmState
from tests.gse.ui.conftest import KEY
from tests.gse.ui.test_acks import click


@pytest.fixture
def two(open_window, rover):
    a = open_window(size=(1400, 900), clock=lambda: 0.0, redraw_hz=50)
    b = open_window(size=(1400, 900), clock=lambda: 0.0, redraw_hz=50)
    a.uplink = Uplink(KEY, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=10)
    return a, b


def both(windows, datagram):
    for w in windows:
        w.feed(datagram)


def state_text(window, level):
    row = window.alarms.keys.index(("slip", level))
    return window.alarms.table.item(row, 1).text()


def test_an_ack_in_one_tool_shows_acknowledged_in_the_other(two, rover, qtbot):
    a, b = two
    both(two, pkt("alarm_event", 1.0, alarm_id=0, level=1, value=0.31, threshold=0.3))
    both(two, pkt("alarm_event", 2.0, alarm_id=1, level=3, previous_level=1, value=0.93, threshold=0.9))
    both(two, pkt("alarm_acks", 2.1, first_id=0, count=2, acked=0))       # nothing acknowledged yet
    assert state_text(b, 3) == "unacknowledged"
    a.alarms.select(3)
    click(qtbot, a.alarms.ack_button)
    cmd = decode_command(rover.recvfrom(4096)[0], KEY)
    assert (cmd.name, cmd["alarm_id"]) == ("ack_alarm", 1)
    both(two, pkt("alarm_acks", 2.2, **ack_fields({int(cmd["alarm_id"])}, 2)))   # the rover's answer
    stuck, caution = b.ground.alarms.alarms[("slip", 3)], b.ground.alarms.alarms[("slip", 1)]
    assert stuck.state is AlarmState.ACKED and state_text(b, 3) == "acknowledged"
    assert b.ground.alarms.alarms[("slip", 2)].acked          # jumped past by the same change
    assert not caution.acked                                   # another change: not acknowledged
    notes = [(e.name, e.note) for e in b.ground.alarms.history.entries if e.event == "acknowledged"]
    assert notes == [("warning", ON_ROVER), ("stuck", ON_ROVER)]
    mine = [(e.name, e.note) for e in a.ground.alarms.history.entries if e.event == "acknowledged"]
    assert mine == [("stuck", ""), ("warning", ON_ROVER)]      # the rover's word on what change 1 raised


def test_an_ack_all_reaches_the_levels_jumped_past_too(two, rover, qtbot):
    a, b = two
    both(two, pkt("alarm_event", 1.0, alarm_id=0, level=3, value=0.95, threshold=0.9))  # 0 -> stuck at once
    click(qtbot, a.alarms.ack_all_button)
    assert decode_command(rover.recvfrom(4096)[0], KEY)["alarm_id"] == 0xFFFF
    both(two, pkt("alarm_acks", 1.2, **ack_fields({0}, 1)))
    assert all(al.acked for al in b.ground.alarms.alarms.values()) and len(b.ground.alarms.alarms) == 3


def test_the_rover_never_un_acknowledges(two, qtbot):
    a, b = two
    both(two, pkt("alarm_event", 1.0, alarm_id=0, level=1, value=0.31, threshold=0.3))
    click(qtbot, b.alarms.ack_all_button)                      # b has no uplink: acknowledged here only
    both(two, pkt("alarm_acks", 1.5, first_id=0, count=1, acked=0))
    assert b.ground.alarms.alarms[("slip", 1)].acked and not a.ground.alarms.alarms[("slip", 1)].acked
