"""Command verification on the real offscreen window, against a plain UDP socket playing the rover's command
port: each command shows its stages (sent, received, accepted or refused with the reason, done: its effect
in the status packet) with their UTC and onboard times; a command with no reply raises the NO REPLY alarm
(acknowledged, shelved, cleared when a resend is answered); an accepted command whose effect does not show
raises NOT DONE; every stage is in the event log."""

import time

import pytest
from PySide6 import QtCore

from estimator.protocols.telemetry import decode_command
from estimator.protocols.telemetry.definitions import PACKETS
from estimator.protocols.telemetry.examples import pkt
from gse.link.uplink import Uplink
from gse.models.alarms import AlarmState
from gse.models.commands import NO_REPLY, NOT_DONE
from tests.gse.ui.conftest import KEY

STOP, RESUME = 0x1C2, 0x1C3


def make(open_window, rover, reply_timeout_s=30.0, tries=3, done_timeout_s=30.0):
    w = open_window(size=(1400, 900), redraw_hz=50)
    w.uplink = Uplink(KEY, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=500,
                      reply_timeout_s=reply_timeout_s, tries=tries)
    w.link.set_uplink(True, "test rover")
    w.tracker.done_timeout_s = done_timeout_s
    return w


def click(qtbot, button):
    qtbot.mouseClick(button, QtCore.Qt.MouseButton.LeftButton)


def stop_wheels(window, rover, qtbot):
    """Stop wheels through its button (arm, then send); the command as the rover read it."""
    click(qtbot, window.link.buttons["Stop wheels"])
    click(qtbot, window.link.buttons["Stop wheels"])
    return decode_command(rover.recvfrom(4096)[0], KEY)


def row(window, number):
    window.show_tab("commands")                       # the tab on screen: its table drawn
    window.commands_panel.refresh()
    table = window.commands_panel.table
    return [table.item(number - 1, c).text() for c in range(table.columnCount())]


def reply(window, apid, seq, t_s, accepted=1, reason=0, detail=""):
    window.feed(pkt("command_reply", t_s, command_apid=apid, cmd_seq=seq, accepted=accepted, reason=reason,
                    detail=detail))


def test_a_command_shows_sent_received_accepted_and_done_with_utc_and_onboard_times(open_window, rover,
                                                                                    qtbot):
    w = make(open_window, rover)
    w.feed(pkt("status", 10.0, wheels_stopped=0))
    cmd = stop_wheels(w, rover, qtbot)
    r = w.tracker.records[0]
    assert (r.name, r.cmd_seq, r.outcome, r.sent_t_s) == ("stop_wheels", cmd.cmd_seq, "pending", 10.0)
    assert r.sent_utc.endswith("Z") and row(w, 1)[5].startswith("waiting (timeout 90 s)")
    reply(w, STOP, cmd.cmd_seq, 10.4)
    assert row(w, 1)[6] == "ACCEPTED" and row(w, 1)[7] == "waiting for wheels held" and r.reply_t_s == 10.4
    w.feed(pkt("status", 11.0, wheels_stopped=0))               # not yet: still waiting
    assert r.outcome == "accepted"
    w.feed(pkt("status", 12.0, wheels_stopped=1))
    assert r.outcome == "done" and r.done_t_s == 12.0 and row(w, 1)[8] == "DONE"
    assert row(w, 1)[7].startswith("wheels held ") and row(w, 1)[4] == "10.00"
    texts = [(e.kind, e.text) for e in w.events.entries if e.kind in ("command", "reply", "verification")]
    assert texts == [("command", f"#1 stop_wheels seq {cmd.cmd_seq} sent"),
                     ("reply", f"#1 stop_wheels seq {cmd.cmd_seq}: ACCEPTED"),
                     ("verification", "#1 stop_wheels done: wheels held in the status packet")]
    assert all(e.utc.endswith("Z") for e in w.events.entries)
    assert [e.t_s for e in w.events.entries if e.kind != "command"] == [10.4, 12.0]
    assert not w.tracker.alarms.shown()


def test_a_refused_command_shows_the_rovers_reason(open_window, rover, qtbot):
    w = make(open_window, rover)
    click(qtbot, w.link.buttons["Resume"])
    cmd = decode_command(rover.recvfrom(4096)[0], KEY)
    reply(w, RESUME, cmd.cmd_seq, 3.0, accepted=0, reason=6, detail="wheels are not held")
    assert row(w, 1)[6] == "REFUSED not_applicable: wheels are not held" and row(w, 1)[8] == "REFUSED"
    w.redraw()
    assert "resume REJECTED (not_applicable)" in w.status.text()


def test_no_reply_resends_then_raises_an_alarm_that_is_acked_shelved_and_cleared_by_a_resend(
        open_window, rover, qtbot):
    w = make(open_window, rover, reply_timeout_s=0.3)
    cmd = stop_wheels(w, rover, qtbot)
    qtbot.waitUntil(lambda: w.tracker.records[0].outcome == "no reply", timeout=20_000)
    copies = [rover.recvfrom(4096)[0] for _ in range(2)]        # the uplink's two resends, the same bytes
    assert all(decode_command(c, KEY).cmd_seq == cmd.cmd_seq for c in copies)
    r = w.tracker.records[0]
    assert r.tries == 3 and row(w, 1)[5] == "NO REPLY in 0.9 s (3 tries)" and row(w, 1)[8] == "NO REPLY"
    alarm = w.tracker.alarms.alarms[("command", NO_REPLY)]
    assert alarm.state is AlarmState.UNACK and alarm.value == 1
    w.redraw()
    assert "NO REPLY: #1 stop_wheels (unacknowledged)" in w.status.text()
    kinds = [e.text for e in w.events.entries]
    assert any("sent again (try 2 of 3)" in t for t in kinds)
    assert any("NO REPLY after 3 tries" in t for t in kinds)
    assert "alarm command NO REPLY raised" in " ".join(kinds)
    panel = w.commands_panel
    panel.refresh()
    panel.select_alarm(NO_REPLY)
    click(qtbot, panel.ack_button)
    assert alarm.state is AlarmState.ACKED
    assert any("NO REPLY acknowledged" in e.text for e in w.events.entries)
    panel.select_alarm(NO_REPLY)
    click(qtbot, panel.shelve_button)
    assert alarm.state is AlarmState.SHELVED
    panel.select(1)
    click(qtbot, panel.resend_button)                           # a new command, a new sequence number
    again = decode_command(rover.recvfrom(4096)[0], KEY)
    assert again.name == "stop_wheels" and again.cmd_seq == cmd.cmd_seq + 1
    assert w.tracker.records[1].resend_of == 1
    reply(w, STOP, again.cmd_seq, 5.0)
    assert not alarm.active and any("NO REPLY cleared" in e.text for e in w.events.entries)


def test_an_accepted_command_whose_effect_never_shows_raises_not_done(open_window, rover, qtbot):
    w = make(open_window, rover, done_timeout_s=0.3)
    cmd = stop_wheels(w, rover, qtbot)
    reply(w, STOP, cmd.cmd_seq, 2.0)
    w.feed(pkt("status", 2.5, wheels_stopped=0))
    qtbot.waitUntil(lambda: w.tracker.records[0].outcome == "not done", timeout=20_000)
    assert row(w, 1)[7] == "NOT SEEN: wheels held in 0.3 s"
    alarm = w.tracker.alarms.alarms[("command", NOT_DONE)]
    assert alarm.state is AlarmState.UNACK
    w.feed(pkt("status", 4.0, wheels_stopped=1))               # it showed after all: done (late)
    assert w.tracker.records[0].outcome == "done" and alarm.state is AlarmState.RTN_UNACK
    late = "#1 stop_wheels done (late): wheels held in the status packet"
    assert any(e.text == late for e in w.events.entries)


def test_a_copy_refused_as_old_after_a_resend_means_an_earlier_copy_got_through(open_window, rover, qtbot):
    w = make(open_window, rover, reply_timeout_s=0.3, tries=100)      # resent, never given up on a slow host
    cmd = stop_wheels(w, rover, qtbot)
    qtbot.waitUntil(lambda: w.tracker.records[0].tries >= 2, timeout=20_000)
    rover.recvfrom(4096)                                        # the resend (the first reply was lost)
    reply(w, STOP, cmd.cmd_seq, 2.0, accepted=0, reason=2, detail="old sequence")
    r = w.tracker.records[0]
    assert r.outcome == "accepted" and r.accepted is None and r.reply_utc
    assert row(w, 1)[6] == "an earlier copy got through (this copy refused as old)"
    w.feed(pkt("status", 3.0, wheels_stopped=1))
    assert r.outcome == "done"
    time.sleep(1.0)
    w.redraw()
    assert not w.tracker.alarms.shown()                         # answered: no NO REPLY


@pytest.mark.parametrize(("name", "values", "status", "effect"), [
    ("resume", {}, {"wheels_stopped": 0}, "wheels not held"),
    ("set_scanning", {"on": 0}, {"scanning": 0}, "scanning off"),
    ("set_scanning", {"on": 1}, {"scanning": 1}, "scanning on"),
    ("new_reference", {}, {"phase": 1}, "phase to_start or reference"),
    ("ack_alarm", {"alarm_id": 3}, None, ""),
])
def test_each_commands_done_stage_is_its_effect_in_the_status_packet(open_window, rover, name, values, status,
                                                                     effect):
    w = make(open_window, rover)
    w.feed(pkt("status", 1.0, wheels_stopped=1, scanning=1 - values.get("on", 0), phase=4))
    w.send_command(name, **values)
    cmd = decode_command(rover.recvfrom(4096)[0], KEY)
    reply(w, PACKETS[name].apid, cmd.cmd_seq, 1.5)
    r = w.tracker.records[0]
    if status is None:                                          # no telemetry of its own: accepted is done
        assert r.outcome == "done" and row(w, 1)[7] == "done (accepted: no telemetry)"
        return
    assert r.outcome == "accepted" and r.effect == effect
    before = {"wheels_stopped": 1, "scanning": 1 - values.get("on", 0), "phase": 4}
    w.feed(pkt("status", 2.0, **{**before, **status}))
    assert r.outcome == "done"


def test_the_alarm_table_and_the_link_log_give_utc_beside_onboard_time(open_window, rover, qtbot):
    w = make(open_window, rover)
    w.utc = lambda: 1_798_000_000.25                          # 2026-12-23T04:26:40.250Z
    w.feed(pkt("alarm_event", 7.5, alarm_id=0, level=1, value=0.31, threshold=0.3))
    table = w.alarms.table
    header = table.horizontalHeaderItem(table.columnCount() - 1).text()
    last = table.columnCount() - 1
    assert header == "since (UTC)" and table.item(0, last).text() == "2026-12-23T04:26:40.250Z"
    assert table.item(0, 5).text() == "7.50"                  # and its onboard time
    click(qtbot, w.link.buttons["Resume"])
    cmd = decode_command(rover.recvfrom(4096)[0], KEY)
    reply(w, RESUME, cmd.cmd_seq, 8.0)
    w.redraw()
    lines = w.link.replies.toPlainText().splitlines()
    assert lines[0].startswith("2026-12-23T04:26:40.250Z sent resume")
    reply_line = f"2026-12-23T04:26:40.250Z reply (onboard t=8.00 s) resume seq {cmd.cmd_seq}: "
    assert lines[1].startswith(reply_line)
