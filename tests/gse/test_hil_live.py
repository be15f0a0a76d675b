"""The tool connected live to a HIL run of slip_ramp, started from its own scenarios panel.

One run serves two checks: the tool's live alarms are the onboard's alarms (each level change with
the same onboard time, value and threshold), and the headless summary of that run's recording lists
the caution, warning and stuck alarms the onboard raised, with the same times, values and thresholds.
"""

import json
import re
import subprocess
from pathlib import Path

import pytest
from PySide6 import QtCore

from estimator.protocols.telemetry import ALL_ALARMS
from gse.link.downlink import Downlink
from gse.link.uplink import Uplink
from gse.ui.window import MainWindow
from tests.pace import SLIP_SPEED, check_pace, pace_note
from tests.processes import script

pytestmark = [pytest.mark.slow, pytest.mark.paced]
F32 = 2e-7
"""Relative tolerance of a float32 on the wire against the onboard's float64."""


LOGGED = re.compile(r"stuck-risk (\w+) at t=([-\d.]+) s: slip ([-\d.naif]+) \(threshold ([-\d.]+), "
                    r"sigma ([-\d.naif]+)\)")


def onboard_alarms(run_dir: Path) -> tuple[list[dict], dict]:
    """The onboard's own record of its alarm changes: summary.json, else (when the bench had to kill
    it before it wrote its results) the lines it logged as each change happened, to their precision."""
    summary = run_dir / "onboard" / "summary.json"
    if summary.exists():
        exact = {"t": 1e-6, "v": F32, "thr": F32, "rel": True}
        return json.loads(summary.read_text())["slip"]["alarms"], exact
    text = (run_dir / "onboard" / "onboard.log").read_text()
    rows = [{"level": m[1], "t_s": float(m[2]), "value": float(m[3]), "threshold": float(m[4]),
             "sigma": float(m[5])} for m in LOGGED.finditer(text)]
    return rows, {"t": 6e-4, "v": 6e-4, "thr": 6e-3, "rel": False}


def same_changes(onboard: list[dict], shown: list[dict], tol: dict) -> None:
    assert [a["level"] for a in onboard] == [a["name"] for a in shown]
    for o, s in zip(onboard, shown, strict=True):
        assert s["t_s"] == pytest.approx(o["t_s"], abs=tol["t"])
        for key, t in (("value", tol["v"]), ("sigma", tol["v"]), ("threshold", tol["thr"])):
            expected = pytest.approx(o[key], rel=t) if tol["rel"] else pytest.approx(o[key], abs=t)
            assert s[key] == expected, key


def commands_both_sides(window, qtbot) -> None:
    """While the reference sweep runs: ack all from the button, then a bad tag and a replayed command;
    the onboard answers each, and the tool shows the two refusals with their reasons."""
    qtbot.waitUntil(lambda: window.uplink is not None, timeout=120_000)
    qtbot.mouseClick(window.alarms.ack_all_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: len(window.ground.commands.replies) >= 1, timeout=20_000)
    assert window.ground.commands.replies[0]["command"] == "ack_alarm"
    forged = Uplink(bytes(32), "{}:{}".format(*window.uplink.rover), first_seq=window.uplink.next_seq + 5)
    try:
        forged.send("ack_alarm", alarm_id=ALL_ALARMS)                      # the wrong key
        window.uplink.sock.sendto(window.uplink.sent_packets[-1], window.uplink.rover)   # replayed
        qtbot.waitUntil(lambda: len(window.ground.commands.rejected) >= 2, timeout=20_000)
    finally:
        forged.close()
    reasons = {r["reason"] for r in window.ground.commands.rejected}
    assert {"bad_tag", "old_sequence"} <= reasons
    window.redraw()
    text = window.link.replies.toPlainText()
    assert "REJECTED (bad_tag" in text and "REJECTED (old_sequence" in text
    qtbot.waitUntil(lambda: window.ground.health.get("commands_rejected", 0) >= 2, timeout=20_000)


def test_live_alarms_are_the_onboards_and_the_recording_replays_them(qtbot, tmp_path):
    window = MainWindow(downlink=Downlink("127.0.0.1:0"))
    qtbot.addWidget(window)
    window.show()
    panel = window.scenarios
    panel.out_root = tmp_path
    try:
        run_dir = panel.run_selected("slip_ramp", extra=("--speed", f"{SLIP_SPEED:g}"))
        commands_both_sides(window, qtbot)
        qtbot.waitUntil(lambda: "exited with" in panel.log.toPlainText(), timeout=280_000)
        window.redraw()
        onboard, tol = onboard_alarms(run_dir)
        ch = window.ground.store.rover["alarm"]
        names = {0: "none", 1: "caution", 2: "warning", 3: "stuck"}
        live = [{"t_s": t, "name": names[int(lv)], "value": v, "threshold": thr, "sigma": sg}
                for t, lv, v, thr, sg in zip(ch.t(), ch.column("level"), ch.column("value"),
                                             ch.column("threshold"), ch.column("sigma"), strict=True)]
        saved = run_dir / "result.json"
        result = json.loads(saved.read_text()) if saved.exists() else {"metrics": {}, "error": "no result"}
        why = f"{pace_note(result['metrics'])}; {result.get('error')}; {panel.log.toPlainText()[-800:]}"
        assert {"caution", "warning", "stuck"} <= {a["level"] for a in onboard}, why
        if result["metrics"]:
            check_pace(result["metrics"], SLIP_SPEED)
        same_changes(onboard, live, tol)
        shown = {a.level: a for a in window.ground.alarms.shown()}
        assert 3 in shown and shown[3].threshold == pytest.approx(0.9, rel=F32)
        assert panel.criteria.rowCount() >= 4 and panel.verdict.text().startswith("slip_ramp:")
        assert window.ground.counters.received["estimator_state"] > 100
        assert window.ground.scenario.verdict is not None                 # the bench's verdict, live
    finally:
        window.close()
    summary = tmp_path / "summary.json"
    proc = subprocess.run([script("rover-gse"), "--replay",
                           str(run_dir / "recording.mcap"), "--summary-json", str(summary), "--screenshot",
                           str(tmp_path / "shot.png")], capture_output=True, text=True, timeout=120,
                          env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    s = json.loads(summary.read_text())
    assert not s["damaged"] and s["packets"]["rejected_total"] == 0
    same_changes(onboard, s["level_changes"], tol)
    order = {"none": 0, "caution": 1, "warning": 2, "stuck": 3}
    levels = [0] + [order[a["level"]] for a in onboard]
    raised = [a for a, before in zip(onboard, levels, strict=False) if order[a["level"]] > before]
    same_changes(raised, [a for a in s["alarms"] if not a["note"]], tol)   # not the levels jumped past
    assert {a["name"] for a in s["alarms"]} >= {"caution", "warning", "stuck"}
    assert s["last_verdict"]["scenario"] == "slip_ramp"
    assert s["last_verdict"]["passed"] == result["passed"]
    assert all(c["state"] for c in s["alarms"])
