"""Two tools on one rover agree on acknowledgements, against the onboard's own ground link (the real
OnboardApp and GroundLink on fake devices, stepped as its main loop; real UDP sockets): its downlink goes
to two offscreen windows, one of them commands; an ack there shows as acknowledged in the other within 1 s,
an ack-all too, for every level the change raised."""

import dataclasses
import json
import time
from types import SimpleNamespace

import pytest
from PySide6 import QtCore

from estimator.onboard.app import OnboardApp
from estimator.onboard.config import TelemetryConfig
from estimator.onboard.ground.session import GroundLink
from estimator.protocols.endpoints import format_endpoint
from estimator.slip.alarms import Level
from gse.link.downlink import Downlink
from gse.link.uplink import Uplink
from gse.models.alarms import ON_ROVER
from tests.estimator.onboard.test_onboard import FakeCan, FakeLrf, MotorSim, _cfg

KEY = bytes(range(100, 132))
AGREE_S = 1.0
"""What must hold: the other tool shows the acknowledgement within 1 s."""


def record(t_s, *changes):
    """One moving line's record with its alarm changes (level, value, threshold)."""
    alarms = tuple(SimpleNamespace(t_s=t_s, level=Level(lv), value=v, threshold=thr, sigma=0.01)
                   for lv, v, thr in changes)
    travel = SimpleNamespace(d_m=0.001, sigma_m=0.001, valid=True, reason="")
    slip = SimpleNamespace(slip=changes[-1][1] if changes else 0.0, sigma=0.01, valid=True, reason="",
                           slip_raw=0.0, v_mps=0.02, travel_m=0.0, rejected=False)
    return SimpleNamespace(index=int(t_s * 20), t_s=t_s, travel=travel, d_cmd_m=0.001, v_cmd_mps=0.02,
                           slip=slip, alarms=alarms)


@pytest.fixture
def rover_and_tools(tmp_path, monkeypatch, open_window):
    monkeypatch.setenv("ROVER_TEST_KEY", KEY.hex())
    tools = [open_window(size=(1400, 900), downlink=Downlink("127.0.0.1:0")) for _ in range(2)]
    send_to = tuple(format_endpoint(*w.downlink.address[:2]) for w in tools)
    tcfg = TelemetryConfig(send_to=send_to, command_port=0, key_env="ROVER_TEST_KEY", tiles=False)
    cfg = dataclasses.replace(_cfg(tmp_path), telemetry=tcfg)
    motor = MotorSim()
    app = OnboardApp(cfg, FakeLrf(motor), FakeCan(motor))
    app.ground = GroundLink(cfg, app)
    loop = QtCore.QTimer()
    loop.timeout.connect(app.step)                    # the onboard's main loop, beside the windows'
    loop.start(10)
    a, b = tools
    a.uplink = Uplink(KEY, json.loads((tmp_path / "out" / "endpoints.json").read_text())["command"])
    for w in tools:
        w.use_telemetry_key(KEY, "127.0.0.1")
    yield app, a, b
    loop.stop()
    app.ground.close()


def raised(window, level):
    alarm = window.ground.alarms.alarms.get(("slip", level))
    return alarm is not None and alarm.active


def acked(window, level):
    alarm = window.ground.alarms.current(("slip", level))
    return alarm is not None and alarm.acked


def agree_after(qtbot, act, other, levels):
    start = time.monotonic()
    act()
    qtbot.waitUntil(lambda: all(acked(other, lv) for lv in levels), timeout=10_000)
    return time.monotonic() - start


def test_an_ack_in_one_tool_shows_in_the_other_within_a_second(rover_and_tools, qtbot):
    app, a, b = rover_and_tools
    qtbot.waitUntil(lambda: bool(a.ground.status and b.ground.status), timeout=10_000)  # the heartbeat
    now = lambda: a.ground.alarms.last_t_s                                   # noqa: E731 (device time)
    app.ground.record(record(now(), (1, 0.31, 0.3)), 0.3)                 # alarm change 0: caution
    qtbot.waitUntil(lambda: raised(a, 1) and raised(b, 1), timeout=10_000)
    a.alarms.select(1)
    click = lambda: qtbot.mouseClick(a.alarms.ack_button, QtCore.Qt.MouseButton.LeftButton)  # noqa: E731
    first = agree_after(qtbot, click, b, [1])
    app.ground.record(record(now(), (3, 0.93, 0.9)), 0.3)                 # change 1: caution -> stuck
    qtbot.waitUntil(lambda: raised(a, 3) and raised(b, 3), timeout=10_000)
    assert not acked(b, 3) and not acked(b, 2)
    every = agree_after(qtbot, a.alarms.acknowledge_all, b, [1, 2, 3])
    notes = {e.note for e in b.ground.alarms.history.entries if e.event == "acknowledged"}
    assert notes == {ON_ROVER} and not b.ground.commands.sent            # b sent nothing: the rover told it
    assert app.ground.acknowledged == {0, 1} and not app.ground.refused  # each command taken at once
    print(f"the other tool agreed {first * 1e3:.0f} ms after an ack, {every * 1e3:.0f} ms after an ack-all")
    assert first < AGREE_S and every < AGREE_S
