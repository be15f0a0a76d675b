"""Limit sets in the real offscreen window and in rover-gse: a limit's alarm has a row of its own in the
alarm table, is acknowledged and shelved there (on the ground only: nothing goes up to the rover), and is
in the history; ``rover-gse --limits FILE`` judges a recording with that set and refuses a bad file
naming it, the key and what is allowed."""

import json
import math
import socket
import subprocess

import pytest
from PySide6 import QtCore

from estimator.protocols.recording import TELEMETRY
from estimator.protocols.telemetry.examples import pkt
from gse.link.uplink import Uplink
from gse.models.limits import load_limits
from tests.gse.recordings import synthetic_drive, write_recording
from tests.gse.ui.conftest import KEY
from tests.processes import script

ENV = {"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"}


@pytest.fixture
def window(open_window, rover):
    w = open_window(size=(1400, 900), clock=lambda: 0.0, redraw_hz=50)
    w.use_limits(load_limits())
    w.uplink = Uplink(KEY, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=10)
    return w


def row_of(window, key):
    return window.alarms.keys.index(key)


def test_a_limit_alarm_has_its_row_and_its_lifecycle_on_the_ground_only(window, rover, qtbot):
    for t in (5.0, 5.3, 5.6):                            # roll 25 deg > 0.4 x 50.7 for 0.6 s
        window.feed(pkt("attitude", t, roll_rad=math.radians(25.0)))
    window.redraw()
    table = window.alarms.table
    row = row_of(window, ("roll_deg", 1))
    assert table.item(row, 0).text() == "ROLL_DEG CAUTION" and table.item(row, 1).text() == "unacknowledged"
    assert table.item(row, 2).text() == "25.000" and table.item(row, 3).text() == "20.280"
    window.alarms.select(1)                              # the row of level 1: roll_deg's caution
    qtbot.mouseClick(window.alarms.ack_button, QtCore.Qt.MouseButton.LeftButton)
    assert table.item(row_of(window, ("roll_deg", 1)), 1).text() == "acknowledged"
    rover.settimeout(0.3)
    with pytest.raises(socket.timeout):                  # a ground limit: no ack_alarm goes up
        rover.recvfrom(4096)
    window.alarms.select(1)
    qtbot.mouseClick(window.alarms.shelve_button, QtCore.Qt.MouseButton.LeftButton)
    assert table.item(row_of(window, ("roll_deg", 1)), 1).text() == "shelved, acknowledged"
    window.tabs.setCurrentIndex(2)                       # the alarm history
    window.history.refresh()
    cells = [window.history.table.item(r, 0).text() + " " + window.history.table.item(r, 3).text()
             for r in range(window.history.table.rowCount())]
    assert cells == ["raised roll_deg caution", "acknowledged roll_deg caution", "shelved roll_deg caution"]


def test_rover_gse_judges_a_recording_with_the_limits_file_given(tmp_path):
    rec = write_recording(tmp_path / "rec.mcap", synthetic_drive(duration_s=6.0))
    limits = tmp_path / "limits.toml"
    limits.write_text('[[limit]]\nname = "pitch_small"\nchannel = "attitude.pitch_rad"\nunit = "deg"\n'
                      'caution = [-1.0, 1.0]\npersist_s = 0.2\n')
    summary = tmp_path / "s.json"
    proc = subprocess.run([script("rover-gse"), "--replay", str(rec), "--limits", str(limits),
                           "--summary-json", str(summary)], capture_output=True, text=True, timeout=120,
                          env=ENV)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(summary.read_text())
    assert s["limits"]["file"] == str(limits) and s["limits"]["names"] == ["pitch_small"]
    raised = s["limits"]["raised"]
    assert raised and {r["name"] for r in raised} == {"pitch_small caution"}
    assert all(abs(r["value"]) > 1.0 and abs(r["threshold"]) == 1.0 for r in raised)
    assert [a["name"] for a in s["alarms"]] == ["caution", "warning"]            # the rover's, apart


def test_rover_gse_refuses_a_bad_limits_file_naming_it_the_key_and_what_is_allowed(tmp_path):
    rec = write_recording(tmp_path / "rec.mcap", [(1.0, TELEMETRY, pkt("status", 1.0))])
    bad = tmp_path / "bad.toml"
    bad.write_text('[tip_over]\nroll_deg = "steep"\npitch_up_deg = 60\npitch_down_deg = 50\n')
    proc = subprocess.run([script("rover-gse"), "--replay", str(rec), "--limits", str(bad), "--summary-json",
                           str(tmp_path / "s.json")], capture_output=True, text=True, timeout=120, env=ENV)
    assert proc.returncode == 2
    assert f"limits file {bad}: tip_over.roll_deg: expected a number, got string 'steep'" in proc.stderr
    assert not (tmp_path / "s.json").exists()


def test_the_pitch_and_roll_limits_are_lines_on_the_attitude_plot_at_each_level(window):
    lines = {(line.label.format, round(line.value(), 2)) for line in window.plots.attitude_limits}
    for level, fraction in (("caution", 0.4), ("warning", 0.6), ("critical", 0.8)):
        want = {(f"roll {level}", round(-fraction * 50.7, 2)), (f"roll {level}", round(fraction * 50.7, 2)),
                (f"pitch {level}", round(-fraction * 55.9, 2)), (f"pitch {level}", round(fraction * 65.0, 2))}
        assert want <= lines, (level, lines)
    assert len(window.plots.attitude_limits) == 12
    window.use_limits(load_limits())                      # a new set replaces the lines, never adds to them
    assert len(window.plots.attitude_limits) == 12
