"""rover-onboard refuses, at start, a config naming a device that cannot be opened, naming it and its URL."""

from __future__ import annotations

import socket

import pytest

from estimator.onboard.cli import main
from estimator.onboard.exits import EXIT_CONFIG, EXIT_DEVICE
from firmware_sim.backends import ManualClock, ScriptedLrf
from firmware_sim.ports import TcpServer
from firmware_sim.scip.sensor import ScipSensor


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _config(tmp_path, lrf_url: str, can_channel: str) -> str:
    path = tmp_path / "onboard.toml"
    path.write_text(f'[lrf]\nurl = "{lrf_url}"\n[can]\ninterface = "slcan"\nchannel = "{can_channel}"\n'
                    f'[output]\ndir = "{tmp_path / "out"}"\n', encoding="utf-8")
    return str(path)


def test_unreachable_lrf_is_named_with_its_url(tmp_path, capsys):
    url = f"socket://127.0.0.1:{_free_port()}"
    assert main(["--config", _config(tmp_path, url, str(tmp_path / "can.pty"))]) == EXIT_DEVICE
    err = capsys.readouterr().err
    assert "lrf" in err and url in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_missing_can_adapter_is_named_with_its_channel(tmp_path, capsys):
    sensor = ScipSensor(ScriptedLrf(ManualClock(1.0)))
    server = TcpServer(sensor.tcp_factory(), port=0).start()
    try:
        channel = str(tmp_path / "no-such-adapter.pty")
        assert main(["--config", _config(tmp_path, server.url, channel)]) == EXIT_DEVICE
    finally:
        server.stop()
    err = capsys.readouterr().err
    assert "can" in err and channel in err


def test_bad_config_exits_with_the_config_code(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[lrf]\nurl = ""\n[can]\ninterface = "slcan"\nchannel = "x"\n[output]\ndir = "o"\n',
                    encoding="utf-8")
    assert main(["--config", str(path)]) == EXIT_CONFIG
    err = capsys.readouterr().err
    assert "lrf.url" in err and "bad.toml" in err


@pytest.fixture(autouse=True)
def _no_signal_handlers(monkeypatch):
    """main() installs SIGTERM/SIGINT handlers; keep the test process's own."""
    monkeypatch.setattr("estimator.onboard.cli._install_signals", lambda stop: None)


def test_replay_with_an_unreadable_config_is_exit_2_naming_the_file(tmp_path, capsys):
    from estimator.protocols.recording import RecordingWriter

    recording = tmp_path / "recording.mcap"
    RecordingWriter(recording).close()
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\x00\xff\xfe")
    bad = tmp_path / "bad.toml"
    bad.write_text("[lrf\n", encoding="utf-8")
    for config, why in ((tmp_path / "missing.toml", "cannot read the onboard config"),
                        (binary, "not a text file"), (bad, "not valid TOML")):
        assert main(["--replay", str(recording), "--config", str(config), "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err
        assert str(config) in err and why in err and "Traceback" not in err, err
