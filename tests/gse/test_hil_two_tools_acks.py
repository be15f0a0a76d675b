"""Two tools on one rover agree on acknowledgements: a HIL run of slip_ramp sends its downlink to two
rover-gse windows (``rover-bench run --telemetry-to A --telemetry-to B``: the onboard sends to each, as a
ground station hands its downlink to every console); an ack in the one that commands shows as
acknowledged in the other, which sent nothing, within 1 s (the onboard's alarm_acks packet). A run that
a loaded host ends before its first caution is skipped, naming its pace."""

import json
import subprocess
import time

import pytest
from PySide6 import QtCore

from estimator.protocols.endpoints import format_endpoint
from gse.link.downlink import Downlink
from gse.link.uplink import Uplink, load_ring
from gse.models.alarms import ON_ROVER
from gse.ui.window import MainWindow
from tests.pace import SLIP_SPEED, pace_note
from tests.processes import child, script, wait_for_file

pytestmark = [pytest.mark.slow, pytest.mark.paced, pytest.mark.timeout(900)]
AGREE_S = 1.0
"""What must hold: the other tool shows the acknowledgement within 1 s."""
HOLD_STUCK = ("--set", "scenario.duration_s=36.0",
              "--set", "slip.profile=[[0.0, 0.0], [5.0, 0.0], [25.0, 1.0], [36.0, 1.0]]")
"""slip_ramp with the stuck slip held 11 s instead of 5: its stuck alarm comes some 2.5 s after the truth
passes 0.9, and the onboard, a few seconds behind its lines on a busy host, had finished its plan before
the ack-all reached it (the other tool never saw it acknowledged)."""


def tool(qtbot) -> MainWindow:
    w = MainWindow(downlink=Downlink("127.0.0.1:0"))
    qtbot.addWidget(w)
    w.show()
    return w


def acked_in(window, level) -> bool:
    alarm = window.ground.alarms.current(("slip", level))
    return alarm is not None and alarm.acked


def raised_unacked(window, level) -> bool:
    alarm = window.ground.alarms.alarms.get(("slip", level))
    return alarm is not None and alarm.active and not alarm.acked


def command_port(endpoints, run) -> str:
    """The onboard's command address from its endpoints.json (written as it starts: read it whole)."""
    end = time.monotonic() + 60
    while True:
        try:
            return json.loads(endpoints.read_text())["command"]
        except (ValueError, KeyError):
            assert run.poll() is None and time.monotonic() < end, "endpoints.json never complete"
            time.sleep(0.1)


def pace(out) -> str:
    result = out / "result.json"
    return pace_note(json.loads(result.read_text()).get("metrics", {})) if result.exists() else "no result"


def seen(window) -> str:
    c = window.ground.counters
    return f"received {dict(c.received)}, rejected {c.total_rejected} ({c.last_error[:200]})"


def agree_after(qtbot, click, other, levels) -> float:
    """Seconds from the operator's click in one tool until the other shows every level acknowledged."""
    start = time.monotonic()
    click()
    qtbot.waitUntil(lambda: all(acked_in(other, lv) for lv in levels), timeout=20_000)
    return time.monotonic() - start


def test_an_ack_in_one_tool_shows_in_the_other_within_a_second(qtbot, tmp_path):
    a, b = tool(qtbot), tool(qtbot)
    out = tmp_path / "slip_ramp"
    targets = [x for w in (a, b) for x in ("--telemetry-to", format_endpoint(*w.downlink.address[:2]))]
    command = [script("rover-bench"), "run", "slip_ramp", "--out", str(out), "--speed", f"{SLIP_SPEED:g}",
               *HOLD_STUCK, *targets]
    try:
        with child(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) as run:
            key, endpoints = out / "onboard" / "command.key", out / "onboard" / "endpoints.json"
            wait_for_file(endpoints, 300, run)
            ring = load_ring(str(key))
            a.uplink = Uplink(ring, command_port(endpoints, run))
            for w in (a, b):
                w.use_telemetry_key(ring, "127.0.0.1")        # the run's telemetry is tagged with its key
            try:
                both = lambda: raised_unacked(a, 1) and raised_unacked(b, 1)  # noqa: E731
                qtbot.waitUntil(lambda: both() or run.poll() is not None, timeout=600_000)
            except Exception:
                pytest.fail(f"no caution in both: {seen(a)} / {seen(b)}")
            if run.poll() is not None:          # a loaded host held the onboard past its CAN watch (exit 3)
                pytest.skip(f"the run ended before its first caution ({pace(out)}; the in-process rover of "
                            f"tests/gse/ui/test_acks_two_tools_onboard.py checks the same): "
                            f"{run.stderr.read()[-600:]!r}")
            a.alarms.select(1)
            click = lambda: qtbot.mouseClick(a.alarms.ack_button, QtCore.Qt.MouseButton.LeftButton)  # noqa: E731
            first = agree_after(qtbot, click, b, [1])
            accepted = lambda: any(r["command"] == "ack_alarm" and r["accepted"]  # noqa: E731
                                   for r in a.ground.commands.replies)
            qtbot.waitUntil(accepted, timeout=5_000)  # a reads its reply on its own poll, maybe after b's ack
            qtbot.waitUntil(lambda: b.ground.alarms.current(("slip", 3)) is not None, timeout=300_000)
            ack_all = lambda: qtbot.mouseClick(a.alarms.ack_all_button, QtCore.Qt.MouseButton.LeftButton)  # noqa: E731
            raised = [lv for lv in (1, 2, 3) if b.ground.alarms.current(("slip", lv)) is not None]
            every = agree_after(qtbot, ack_all, b, raised)
    finally:
        for w in (a, b):
            w.close()
    notes = [e.note for e in b.ground.alarms.history.entries if e.event == "acknowledged"]
    assert notes and set(notes) == {ON_ROVER}, notes           # b sent nothing: the rover told it
    assert b.uplink is None or not b.ground.commands.sent
    print(f"the other tool agreed {first:.3f} s after an ack, {every:.3f} s after an ack-all")
    assert first < AGREE_S and every < AGREE_S, (first, every)
