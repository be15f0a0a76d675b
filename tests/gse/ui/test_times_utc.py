"""Onboard time and UTC together, on the real offscreen window: the plots' time axis (each tick's onboard
seconds and, under it, its UTC) and their hover readout, the summary's alarms and alarms shown, and the
health panel's last command with its reply. The UTC of an onboard time is the tool's mapping: the UTC
the latest heartbeat came, plus the onboard time since it (gse/models/onboard_utc.py)."""

import socket
from datetime import UTC, datetime

import pytest

from estimator.protocols.telemetry.examples import pkt
from gse.link.uplink import Uplink
from gse.models.alarm_history import utc_text
from gse.models.summary import build_summary
from gse.ui.alarms_panel import COLUMNS

KEY = bytes(range(32))
EPOCH_S = datetime(2026, 12, 24, 0, 0, 0, tzinfo=UTC).timestamp()
"""The window's UTC is EPOCH_S + its operator clock: the clock at 100 s is 00:01:40 UTC."""


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.fixture
def window(open_window):
    clock = Clock()
    w = open_window(size=(1400, 900), clock=clock, redraw_hz=50, stale_after_s=1e6)
    w.utc = lambda: EPOCH_S + clock.t
    w.test_clock = clock
    return w


def status(t_s, boot_id=9):
    return pkt("status", t_s, boot_id=boot_id, uptime_s=t_s, phase=4, lrf_age_s=0.01, amu_age_s=0.01,
               motors_age_s=0.01)


def drive(window, t0_s, n=40, seq0=0):
    for i in range(n):
        t = t0_s + 0.1 * i
        window.feed(pkt("estimator_state", t, seq=seq0 + i, line_index=seq0 + i, slip=0.1))


def test_the_time_axis_gives_the_utc_of_each_onboard_tick(window):
    window.plots.span.setCurrentText("all")
    drive(window, 4.0)
    window.redraw()
    axis = window.plots.time_axis
    assert axis.tickStrings([5.0, 6.0], 1.0, 1.0) == ["5", "6"]          # no heartbeat yet: onboard alone
    assert axis.labelText == "onboard time (s)"
    window.feed(status(5.0))                                # the heartbeat of onboard 5.0 s came at 00:01:40
    window.redraw()
    assert axis.tickStrings([5.0, 6.0], 1.0, 1.0) == ["5\n00:01:40", "6\n00:01:41"]
    assert axis.tickStrings([5.0, 5.5], 1.0, 0.5) == ["5.0\n00:01:40.0", "5.5\n00:01:40.5"]
    assert axis.labelText == "onboard time (s), UTC 2026-12-24"
    values = [v for _, level in axis.tickValues(*axis.range, axis.width()) for v in level]
    drawn = axis.tickStrings(values, 1.0, 1.0)
    assert values and all("\n00:01:" in text for text in drawn)
    assert window.plots.hover["slip"].show_at(6.0).startswith("t=6.00 s (UTC 00:01:41.000)")
    assert not window.grab().isNull()                       # two-line ticks paint
    window.test_clock.t = 200.0                             # the rover restarts: a new boot's heartbeat
    window.feed(status(1.0, boot_id=10))
    drive(window, 1.0, seq0=100)
    window.redraw()
    assert axis.tickStrings([1.0], 1.0, 1.0) == ["1\n00:03:20"]


def test_the_summary_gives_each_alarm_and_each_shown_alarm_its_utc(window):
    window.feed(status(5.0))
    window.test_clock.t = 100.5
    window.feed(pkt("alarm_event", 5.5, alarm_id=0, level=1, value=0.31, threshold=0.3))
    window.test_clock.t = 101.0
    window.feed(pkt("alarm_event", 6.0, seq=1, alarm_id=1, level=2, previous_level=1, value=0.52,
                    threshold=0.5))
    window.redraw()
    s = build_summary(window.ground)
    caution, warning = utc_text(EPOCH_S + 100.5), utc_text(EPOCH_S + 101.0)
    assert caution == "2026-12-24T00:01:40.500Z"
    assert [(a["name"], a["t_s"], a["utc"]) for a in s["alarms"]] == [("caution", 5.5, caution),
                                                                       ("warning", 6.0, warning)]
    shown = {a["name"]: a["since_utc"] for a in s["alarms_shown"]}
    assert shown == {"caution": caution, "warning": warning}
    table = window.alarms.table                             # the alarm table says the same
    utc_col = COLUMNS.index("since (UTC)")
    assert sorted(table.item(r, utc_col).text() for r in range(table.rowCount())) == [caution, warning]
    assert [c["utc"] for c in s["level_changes"]] == [caution, warning]  # their onboard times' UTC


def test_the_last_command_and_its_reply_carry_their_utc(window):
    rover = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rover.bind(("127.0.0.1", 0))
    try:
        window.uplink = Uplink(KEY, f"127.0.0.1:{rover.getsockname()[1]}", first_seq=40)
        window.link.set_uplink(True, "test rover")
        window.feed(status(5.0))
        window.send_command("stop_wheels")
        window.redraw()
        sent = "last command: stop_wheels seq 40, sent 2026-12-24T00:01:40.000Z"
        assert window.health_panel.command.text() == f"{sent}: no reply yet"
        window.test_clock.t = 100.25
        window.feed(pkt("command_reply", 5.2, command_apid=0x1C2, cmd_seq=40, accepted=1))
        window.redraw()
        assert window.health_panel.command.text() == (
            f"{sent}: ACCEPTED (onboard t=5.20 s, UTC 2026-12-24T00:01:40.250Z)")
    finally:
        rover.close()


def test_a_replayed_reply_gets_the_utc_of_its_onboard_time(window):
    window.feed(status(5.0))                                # a recording's reply: no command of this tool
    window.test_clock.t = 101.0
    window.feed(pkt("command_reply", 5.7, command_apid=0x1C2, cmd_seq=7, accepted=0, reason=6,
                    detail="not now"))
    window.redraw()
    assert window.health_panel.command.text() == (
        "last reply: stop_wheels seq 7 REJECTED (not_applicable: not now; onboard t=5.70 s, "
        "UTC 2026-12-24T00:01:40.700Z)")
