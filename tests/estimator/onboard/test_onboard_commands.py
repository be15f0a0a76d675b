"""Ground commands act on the onboard for real: wheels held and released, scanning off and on, a new
reference sweep; each answered on the downlink, refusals counted (fake drivers, real UDP sockets)."""

from __future__ import annotations

import dataclasses
import json
import socket

import pytest

from estimator.errors import ConfigError
from estimator.onboard.app import OnboardApp
from estimator.onboard.config import TelemetryConfig
from estimator.onboard.ground.link import load_key
from estimator.onboard.ground.session import GroundLink
from estimator.protocols import telemetry as tm
from tests.estimator.onboard.test_onboard import FakeCan, FakeLrf, MotorSim, _cfg

KEY = bytes(range(100, 132))


@pytest.fixture
def rig(tmp_path, monkeypatch):
    monkeypatch.setenv("ROVER_TEST_KEY", KEY.hex())
    ground = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ground.bind(("127.0.0.1", 0))
    ground.setblocking(False)
    tcfg = TelemetryConfig(send_to=(f"127.0.0.1:{ground.getsockname()[1]}",), command_port=0,
                           key_env="ROVER_TEST_KEY", tiles=False)
    cfg = dataclasses.replace(_cfg(tmp_path), telemetry=tcfg)
    motor = MotorSim()
    app = OnboardApp(cfg, FakeLrf(motor), FakeCan(motor))
    app.ground = GroundLink(cfg, app)
    endpoints = json.loads((tmp_path / "out" / "endpoints.json").read_text())
    host, _, port = endpoints["command"].rpartition(":")
    yield app, motor, ground, (host, int(port))
    app.ground.close()
    ground.close()


def _replies(sock: socket.socket) -> list[tm.Packet]:
    """Command replies among the datagrams waiting (the rest is read and dropped)."""
    out = []
    while True:
        try:
            data = sock.recv(4096)
        except BlockingIOError:
            return out
        out.extend(p for p in tm.decode_datagram(data) if p.name == "command_reply")


def _command(app, ground, up, name, seq, values=None, key=KEY) -> tm.Packet:
    ground.sendto(tm.encode_command(name, seq, key, values or {}), up)
    for _ in range(20):
        app.step()
        replies = _replies(ground)
        if replies:
            return replies[-1]
    raise AssertionError(f"no reply to {name}")


def _until(app, ground, cond, passes=3000):
    for _ in range(passes):
        if cond():
            return
        app.step()
        _replies(ground)
    raise AssertionError("condition never met")


def test_commands_act_on_wheels_scanning_and_reference(rig):
    app, motor, ground, up = rig
    app._send(app.controller.start())
    _until(app, ground, lambda: app.controller.phase == "moving")
    app.step()
    assert motor.speed == pytest.approx(0.02)
    assert _command(app, ground, up, "stop_wheels", 1)["accepted"] == 1
    for _ in range(20):
        app.step()
        _replies(ground)
    assert motor.speed == 0.0 and app.wheels.held
    reply = _command(app, ground, up, "resume", 2)
    assert reply["accepted"] == 1 and motor.speed == pytest.approx(0.02)
    assert _command(app, ground, up, "resume", 3)["reason"] == 6  # not held: not applicable

    assert _command(app, ground, up, "set_scanning", 4, {"on": 0})["accepted"] == 1
    assert app.lrf.streaming is False
    off_before = app.counters.lines_scanning_off
    for _ in range(30):
        app.step()
        _replies(ground)
    assert app.counters.lines_scanning_off > off_before
    assert _command(app, ground, up, "set_scanning", 5, {"on": 1})["accepted"] == 1
    assert app.lrf.streaming is True

    assert _command(app, ground, up, "new_reference", 6)["accepted"] == 1
    assert app.controller.phase == "to_start" and motor.speed == 0.0
    _until(app, ground, lambda: app.controller.phase == "reference")
    assert app.controller.references == 1
    assert _command(app, ground, up, "new_reference", 7)["reason"] == 6  # not while sweeping

    bad = _command(app, ground, up, "stop_wheels", 8, key=bytes(32))
    old = _command(app, ground, up, "stop_wheels", 6)
    assert (tm.REJECT_REASONS[bad["reason"]], tm.REJECT_REASONS[old["reason"]]) == ("bad_tag", "old_sequence")
    assert not app.wheels.held
    summary = app.ground.summary()
    assert summary["commands_accepted"] == 5 and summary["commands_rejected"] == 4
    assert summary["commands_rejected_by_reason"] == {"not_applicable": 2, "bad_tag": 1, "old_sequence": 1}


def test_ack_alarm_names_a_sent_alarm_or_all(rig):
    app, _, ground, up = rig
    assert tm.REJECT_REASONS[_command(app, ground, up, "ack_alarm", 1, {"alarm_id": 3})["reason"]] == \
        "not_applicable"
    assert _command(app, ground, up, "ack_alarm", 2, {"alarm_id": tm.ALL_ALARMS})["accepted"] == 1
    bad = _command(app, ground, up, "set_scanning", 3, {"on": 7})
    assert (bad["accepted"], tm.REJECT_REASONS[bad["reason"]]) == (0, "bad_argument") and app.scan.on
    garbage = _command(app, ground, up, "stop_wheels", 4, key=KEY)  # still accepted after a refusal
    assert garbage["accepted"] == 1
    ground.sendto(b"\x00\x01junk", up)
    app.step()
    assert app.ground.summary()["commands_rejected_by_reason"] == {"not_applicable": 1, "bad_argument": 1,
                                                                   "malformed": 1}


def test_key_sources(tmp_path):
    (tmp_path / "k").write_text(KEY.hex())
    (tmp_path / "k").chmod(0o600)
    assert load_key(TelemetryConfig(key_file=str(tmp_path / "k"))).signing.secret == KEY
    assert load_key(TelemetryConfig(key_env="K"), {"K": KEY.hex()}).signing.secret == KEY
    assert load_key(TelemetryConfig()) is None
    with pytest.raises(ConfigError, match="no such environment variable"):
        load_key(TelemetryConfig(key_env="K"), {})
    with pytest.raises(ConfigError, match="cannot be read"):
        load_key(TelemetryConfig(key_file=str(tmp_path / "none")))
    with pytest.raises(ConfigError, match=r"TelemetryConfig: send_to: 'localhost': allowed 'host:port' "
                                          r"with a port in 1\.\.65535"):
        TelemetryConfig(send_to=("localhost",))


class QuietLrf(FakeLrf):
    """The LRF as the real one behaves: while its stream is stopped (QT), it sends no line."""

    def poll(self):
        lines = super().poll()
        return lines if getattr(self, "streaming", True) else []


def test_lines_not_scanned_while_scanning_is_off_are_not_lost(rig):
    app, motor, ground, up = rig
    app.lrf = app.scan.lrf = QuietLrf(motor)
    app._send(app.controller.start())
    _until(app, ground, lambda: app.gaps.received >= 10)
    assert _command(app, ground, up, "set_scanning", 1, {"on": 0})["accepted"] == 1
    received = app.gaps.received
    t_off = motor.t_s
    _until(app, ground, lambda: motor.t_s > t_off + 1.0)  # about 20 rotations not scanned
    assert app.gaps.received == received
    assert _command(app, ground, up, "set_scanning", 2, {"on": 1})["accepted"] == 1
    _until(app, ground, lambda: app.gaps.received > received + 5)
    assert app.gaps.lost == 0 and app.gaps.out_of_order == 0, (app.gaps.lost, motor.t_s - t_off)
    t_on = motor.t_s
    app.lrf.next_t += 0.2  # then four lines really lost on the link: still counted
    _until(app, ground, lambda: motor.t_s > t_on + 0.5)
    assert app.gaps.lost == 4
