"""Command verification against a real ``rover-onboard`` (its devices emulated by ``rover-bench devices``),
from the real offscreen window on its own downlink socket: Stop wheels is sent, received and accepted (the
onboard's command_reply) and done (the wheels held in its status packet); Resume is done when the status
says they are not held; a second Resume is refused with the onboard's reason; each stage is archived and
the archive replays the command table as it was."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from PySide6 import QtCore

from bench.hil.onboard_config import onboard_tables, to_toml
from estimator.protocols.telemetry.keys import load_key_file
from gse.link.archive import SessionArchive
from gse.link.downlink import Downlink
from gse.link.replay import Player
from gse.link.uplink import Uplink
from gse.ui.replay import play_headless
from tests import processes

pytestmark = [pytest.mark.slow, pytest.mark.paced]


def _onboard(tmp_path: Path, endpoints: dict, send_to: str) -> Path:
    plan = {**endpoints["plan"], "moving_s": 120.0}        # drives on until the test stops it (SIGTERM)
    tables = onboard_tables(endpoints, tmp_path / "out", wheels=tuple(endpoints["wheels"]), plan=plan,
                            estimator={}, extra={"telemetry": {"send_to": [send_to], "command_port": 0,
                                                               "key_file": str(tmp_path / "command.key"),
                                                               "tiles": False}})
    path = tmp_path / "onboard.toml"
    path.write_text(to_toml(tables), encoding="utf-8")
    return path


def _command_address(out: Path, proc: subprocess.Popen, err: Path) -> str:
    end = time.monotonic() + 120
    while not (out / "endpoints.json").exists():
        assert proc.poll() is None, err.read_text()
        assert time.monotonic() < end, "the onboard never wrote endpoints.json"
        time.sleep(0.1)
    return json.loads((out / "endpoints.json").read_text())["command"]


def click(qtbot, button):
    qtbot.mouseClick(button, QtCore.Qt.MouseButton.LeftButton)


def test_stop_wheels_and_resume_are_verified_by_the_onboards_reply_and_status(open_window, qtbot, tmp_path):
    key_path = tmp_path / "command.key"
    fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as f:
        f.write(os.urandom(32).hex() + "\n")
    ring = load_key_file(key_path)
    err_path = tmp_path / "onboard.err"
    with contextlib.ExitStack() as stack:
        downlink = Downlink("127.0.0.1:0", allow_from="127.0.0.1")
        archive = SessionArchive(tmp_path / "sessions")
        window = open_window(size=(1400, 900), downlink=downlink, telemetry_key=ring)
        window.attach_archive(archive)
        _, endpoints = stack.enter_context(processes.devices("--scenario", "ramp_pitch"))
        err = stack.enter_context(err_path.open("w", encoding="utf-8"))
        config = _onboard(tmp_path, endpoints, "{}:{}".format(*downlink.address[:2]))
        onboard = stack.enter_context(processes.child([processes.script("rover-onboard"), "--config",
                                                       str(config)], how=signal.SIGTERM, stderr=err))
        address = _command_address(tmp_path / "out", onboard, err_path)
        window.uplink = Uplink(ring, address, first_seq=1000, reply_timeout_s=3.0, tries=5)
        window.link.set_uplink(True, f"the onboard at {address}")
        window.tracker.done_timeout_s = 30.0                 # a loaded machine: the status comes 1 Hz
        qtbot.waitUntil(lambda: bool(window.ground.status), timeout=120_000)
        for label in ("Stop wheels", "Stop wheels", "Resume", "Resume"):
            n = len(window.tracker.records)
            click(qtbot, window.link.buttons[label])
            if label == "Stop wheels" and n == 0 and window.link.armed:
                continue                                     # armed: the second click sends it
            qtbot.waitUntil(lambda n=n: len(window.tracker.records) > n and window.tracker.records[n].outcome
                            in ("done", "refused", "no reply", "not done"), timeout=120_000)
        outcomes = [(r.name, r.outcome, r.reason) for r in window.tracker.records]
        processes.stop(onboard)                              # the rover gone: a command gets no reply
        window.uplink.reply_timeout_s, window.uplink.tries = 0.5, 3
        click(qtbot, window.link.buttons["Scanning off"])
        qtbot.waitUntil(lambda: window.tracker.records[-1].outcome == "no reply", timeout=60_000)
        no_reply = window.tracker.alarms.alarms[("command", 2)]
        stop, resume, again, lost = window.tracker.records
        window.show_tab("commands")                       # the tab on screen: its table drawn
        window.commands_panel.refresh()
        live = [[window.commands_panel.table.item(r, c).text() for c in range(9)] for r in range(4)]
        window.close()
    assert outcomes == [("stop_wheels", "done", ""), ("resume", "done", ""),
                        ("resume", "refused", "not_applicable")], err_path.read_text()[-2000:]
    assert stop.accepted and stop.effect == "wheels held" and stop.done_t_s >= stop.reply_t_s
    assert resume.effect == "wheels not held" and again.detail == "wheels are not held"
    assert all(r.sent_utc < r.reply_utc for r in (stop, resume, again))
    assert lost.tries == 3 and not lost.reply_utc and no_reply.active and no_reply.value == 1
    replayed = open_window(size=(1400, 900))
    play_headless(replayed, Player.open(archive.folder / "session.mcap"))
    replayed.show_tab("commands")                       # the tab on screen: its table drawn
    replayed.commands_panel.refresh()
    assert [[replayed.commands_panel.table.item(r, c).text() for c in range(9)] for r in range(4)] == live
    assert replayed.tracker.alarms.alarms[("command", 2)].active      # NO REPLY, as it was
