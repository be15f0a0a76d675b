"""The live session's archive, from the real offscreen window on a real downlink socket, a plain UDP socket
playing the rover: every datagram received (with its receive time) and every command sent is in the session's
MCAP with the event log; the folder holds the alarm history, the command log and the event log with UTC and
onboard times; and a replay of the archive shows the commands, the events and the acknowledged alarm as they
were."""

import csv
import json
import socket
import time

from PySide6 import QtCore

from estimator.protocols.recording import COMMANDS, TELEMETRY, read_recording
from estimator.protocols.telemetry import decode_command
from estimator.protocols.telemetry.examples import pkt
from gse.link.archive import EVENTS_TOPIC, SessionArchive
from gse.link.downlink import Downlink
from gse.link.replay import Player
from gse.link.uplink import Uplink
from gse.ui.replay import play_headless
from tests.gse.ui.conftest import KEY


def click(qtbot, button):
    qtbot.mouseClick(button, QtCore.Qt.MouseButton.LeftButton)


def cells(table):
    return [[table.item(r, c).text() for c in range(table.columnCount())] for r in range(table.rowCount())]


def test_the_archive_holds_what_came_and_went_and_replays_as_it_was(open_window, rover, qtbot, tmp_path):
    downlink = Downlink("127.0.0.1:0")
    archive = SessionArchive(tmp_path / "sessions")
    downlink.tap = archive.received
    w = open_window(size=(1400, 900), downlink=downlink, redraw_hz=20,
                    uplink=Uplink(KEY, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=900))
    w.attach_archive(archive)
    address = downlink.address[:2]
    sent, tx = [], socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(*datagrams):
        before = time.time_ns()
        for d in datagrams:
            tx.sendto(d, address)
            sent.append((before, d))
        qtbot.waitUntil(lambda: w.ground.counters.total_received + w.ground.counters.total_rejected
                        >= len(sent), timeout=20_000)

    try:
        send(pkt("status", 1.0, seq=0), pkt("alarm_event", 1.2, seq=0, alarm_id=0, level=1, value=0.31,
                                              threshold=0.3), b"\x00garbage")
        w.alarms.select(1)
        click(qtbot, w.alarms.ack_button)                                    # ack_alarm 0 goes up
        ack = decode_command(rover.recvfrom(4096)[0], KEY)
        click(qtbot, w.link.buttons["Stop wheels"])
        click(qtbot, w.link.buttons["Stop wheels"])
        stop = decode_command(rover.recvfrom(4096)[0], KEY)
        send(pkt("command_reply", 1.5, seq=0, command_apid=0x1C1, cmd_seq=ack.cmd_seq),
             pkt("command_reply", 1.6, seq=1, command_apid=0x1C2, cmd_seq=stop.cmd_seq),
             pkt("status", 2.0, seq=1, wheels_stopped=1))
        qtbot.waitUntil(lambda: [r.outcome for r in w.tracker.records] == ["done", "done"], timeout=20_000)
        w.show_tab("commands")                       # the tab on screen: its table drawn
        w.commands_panel.refresh()
        live_commands = cells(w.commands_panel.table)
        live_events = [(e.utc, e.kind, e.text) for e in w.events.entries]
    finally:
        tx.close()
        w.close()
    folder = archive.folder
    assert folder.parent == tmp_path / "sessions" and folder.name.startswith("session-20")
    rec = read_recording(folder / "session.mcap")
    assert rec.complete and not rec.damaged and rec.metadata["session"]["tool"] == "rover-gse"
    received = rec.topic(TELEMETRY)
    assert [m.data for m in received] == [d for _, d in sent]              # every datagram, the bad one too
    assert all(before <= m.log_time_ns <= before + 10**10                     # its receive time (UTC ns)
               for (before, _), m in zip(sent, received, strict=True))
    assert [decode_command(m.data, KEY).cmd_seq for m in rec.topic(COMMANDS)] == [ack.cmd_seq, stop.cmd_seq]
    recorded = [json.loads(m.data) for m in rec.topic(EVENTS_TOPIC)]
    assert [(e["utc"], e["kind"], e["text"]) for e in recorded] == live_events
    assert [json.loads(line)["text"] for line in (folder / "events.jsonl").read_text().splitlines()] == [
        text for _, _, text in live_events]
    texts = [text for _, _, text in live_events]
    assert "alarm CAUTION raised value 0.310 threshold 0.300" in texts
    assert "alarm CAUTION acknowledged" in texts
    assert any(t.startswith("#2 stop_wheels done") for t in texts)
    log = list(csv.DictReader((folder / "commands.csv").open()))
    assert [(r["command"], r["result"]) for r in log] == [("ack_alarm", "done"), ("stop_wheels", "done")]
    assert all(r["sent_utc"].endswith("Z") and r["reply_utc"].endswith("Z") for r in log)
    assert log[1]["reply_onboard_t_s"] == "1.60" and log[1]["done_onboard_t_s"] == "2.00"
    history = list(csv.DictReader((folder / "alarms.csv").open()))
    assert [h["event"] for h in history] == ["raised", "acknowledged"] and all(h["utc"] for h in history)
    assert (folder / "events.csv").read_text().startswith("utc,onboard_t_s,kind,text\n")

    again = open_window(size=(1400, 900))                                   # the shift handed over
    play_headless(again, Player.open(folder / "session.mcap"))
    again.show_tab("commands")                       # the tab on screen: its table drawn
    again.commands_panel.refresh()
    assert cells(again.commands_panel.table) == live_commands
    assert [(e.utc, e.kind, e.text) for e in again.events.entries] == live_events
    caution = again.ground.alarms.shown()[0]
    assert caution.name == "caution" and caution.acked                     # acknowledged, as it was


def test_resends_and_shelvings_are_archived_and_replayed(open_window, rover, qtbot, tmp_path):
    downlink = Downlink("127.0.0.1:0")
    archive = SessionArchive(tmp_path)
    w = open_window(size=(1400, 900), downlink=downlink, redraw_hz=20,
                    uplink=Uplink(KEY, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=40,
                                  reply_timeout_s=0.3))
    w.attach_archive(archive)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        caution = pkt("alarm_event", 3.0, alarm_id=0, level=1, value=0.33, threshold=0.3)
        tx.sendto(caution, downlink.address[:2])
        qtbot.waitUntil(lambda: bool(w.ground.alarms.shown()), timeout=20_000)
    w.alarms.select(1)
    click(qtbot, w.alarms.shelve_button)                                  # the caution, for 10 min
    click(qtbot, w.link.buttons["Resume"])                                # the rover never answers
    qtbot.waitUntil(lambda: w.tracker.records[0].outcome == "no reply", timeout=20_000)
    w.show_tab("commands")
    w.commands_panel.refresh()
    w.commands_panel.select_alarm(2)
    click(qtbot, w.commands_panel.shelve_button)
    w.close()
    copies = [m.data for m in read_recording(archive.folder / "session.mcap").topic(COMMANDS)]
    assert len(copies) == 3 and len(set(copies)) == 1                     # the first send and two resends
    again = open_window(size=(1400, 900))
    play_headless(again, Player.open(archive.folder / "session.mcap"))
    assert [a.state_text() for a in again.ground.alarms.shown()] == ["shelved, unacknowledged"]
    no_reply = again.tracker.alarms.alarms[("command", 2)]
    assert no_reply.active and no_reply.state_text() == "shelved, unacknowledged"
    assert again.tracker.records[0].outcome == "no reply" and again.tracker.records[0].tries == 3
