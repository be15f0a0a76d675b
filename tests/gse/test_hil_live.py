"""The tool connected live to a HIL run of slip_ramp, started from its own scenarios panel.

One run serves two checks: the tool's live alarms are the onboard's alarms (each level change with
the same onboard time, value and threshold), and the headless summary of that run's recording lists
the caution, warning and stuck alarms the onboard raised, with the same times, values and thresholds.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from gse.link.downlink import Downlink
from gse.ui.window import MainWindow

pytestmark = pytest.mark.slow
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


def test_live_alarms_are_the_onboards_and_the_recording_replays_them(qtbot, tmp_path):
    window = MainWindow(downlink=Downlink("127.0.0.1:0"))
    qtbot.addWidget(window)
    window.show()
    panel = window.scenarios
    panel.out_root = tmp_path
    try:
        run_dir = panel.run_selected("slip_ramp", extra=("--speed", "4"))
        qtbot.waitUntil(lambda: "exited with" in panel.log.toPlainText(), timeout=280_000)
        window.redraw()
        onboard, tol = onboard_alarms(run_dir)
        ch = window.ground.store.rover["alarm"]
        names = {0: "none", 1: "caution", 2: "warning", 3: "stuck"}
        live = [{"t_s": t, "name": names[int(lv)], "value": v, "threshold": thr, "sigma": sg}
                for t, lv, v, thr, sg in zip(ch.t(), ch.column("level"), ch.column("value"),
                                             ch.column("threshold"), ch.column("sigma"), strict=True)]
        assert {"caution", "warning", "stuck"} <= {a["level"] for a in onboard}
        same_changes(onboard, live, tol)
        shown = {a.level: a for a in window.ground.alarms.shown()}
        assert 3 in shown and shown[3].threshold == pytest.approx(0.9, rel=F32)
        assert panel.criteria.rowCount() >= 4 and panel.verdict.text().startswith("slip_ramp:")
        assert window.ground.counters.received["estimator_state"] > 100
        assert window.ground.scenario.verdict is not None                 # the bench's verdict, live
    finally:
        window.close()
    summary = tmp_path / "summary.json"
    proc = subprocess.run([str(Path(sys.executable).with_name("rover-gse")), "--replay",
                           str(run_dir / "recording.mcap"), "--summary-json", str(summary), "--screenshot",
                           str(tmp_path / "shot.png")], capture_output=True, text=True, timeout=120,
                          env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    s = json.loads(summary.read_text())
    assert not s["damaged"] and s["packets"]["rejected_total"] == 0
    same_changes(onboard, s["level_changes"], tol)
    raised = [a for a in onboard if a["level"] != "none"]
    same_changes(raised, s["alarms"], tol)
    assert {a["name"] for a in s["alarms"]} >= {"caution", "warning", "stuck"}
    assert s["last_verdict"]["scenario"] == "slip_ramp"
    result = json.loads((run_dir / "result.json").read_text())
    assert s["last_verdict"]["passed"] == result["passed"]
    assert all(c["state"] for c in s["alarms"])
