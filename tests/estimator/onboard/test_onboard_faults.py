"""rover-onboard, run as a user runs it, against ports that open but are wrong: a silent LRF, a silent
CAN channel, a port of another protocol, an adapter with no bus traffic, a binary config, an
unwritable output folder. Each ends with its documented code and a message naming the device, its
URL and what was seen; none prints a traceback.

Time: each fault is found within its stated time (at most 1.5 s here), so a run ends within 10 s
of wall time on an idle machine. The interpreter's own start-up (imports) is not the onboard's
detection time and grows with the machine's load, so the limit is asserted beyond the start-up
measured in the same session (a config that does not exist: exit 2 right after the imports)."""

from __future__ import annotations

import os
import socket
import subprocess
import time
from pathlib import Path

import pytest

from estimator.onboard.exits import EXIT_CONFIG, EXIT_DEVICE
from firmware_sim.backends import ManualClock, ScriptedLrf
from firmware_sim.can.bus import CanBus
from firmware_sim.can.slcan_adapter import SlcanAdapter
from firmware_sim.ports import PtyPort, TcpServer
from firmware_sim.scip.sensor import ScipSensor
from tests.processes import script

ONBOARD = script("rover-onboard")


def run_onboard(config: Path, timeout_s: float = 60.0) -> tuple[int, str, float]:
    """Exit code, stderr and wall seconds of one rover-onboard run."""
    t0 = time.monotonic()
    done = subprocess.run([ONBOARD, "--config", str(config)], capture_output=True, text=True,
                          timeout=timeout_s)
    return done.returncode, done.stderr, time.monotonic() - t0


def write_config(tmp_path: Path, lrf_url: str, can_channel: str, extra: str = "") -> Path:
    path = tmp_path / "onboard.toml"
    path.write_text(f'[lrf]\nurl = "{lrf_url}"\n[can]\ninterface = "slcan"\nchannel = "{can_channel}"\n'
                    f'extra = {{sleep_after_open = 0.0}}\n{extra}[output]\ndir = "{tmp_path / "out"}"\n',
                    encoding="utf-8")
    return path


@pytest.fixture
def lrf_server():
    """An answering SCIP emulator on TCP (a scripted, standing LRF)."""
    sensor = ScipSensor(ScriptedLrf(ManualClock(1.0)))
    server = TcpServer(sensor.tcp_factory(), port=0).start()
    yield server
    server.stop()


@pytest.fixture
def silent_listener():
    """A TCP port that accepts connections (the kernel's backlog) and never says a word."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(4)
    yield f"socket://127.0.0.1:{sock.getsockname()[1]}"
    sock.close()


@pytest.fixture
def silent_pty():
    """A pty whose other end nobody serves."""
    master, slave = os.openpty()
    yield os.ttyname(slave)
    os.close(master)
    os.close(slave)


DETECT_S = 8.0
"""Most wall seconds a fault may take beyond the interpreter's start-up (stated times are <= 1.5 s), on
a machine that starts rover-onboard in IDLE_STARTUP_S; a slower start-up (a loaded machine) scales it."""
IDLE_STARTUP_S = 1.5
"""Start-up of rover-onboard that DETECT_S assumes (measured 0.9-1.1 s on the 2-core machine at load 1.6)."""


@pytest.fixture(scope="module")
def startup_s(tmp_path_factory) -> float:
    """Wall seconds rover-onboard needs to start and exit at once (a config file that does not exist)."""
    missing = tmp_path_factory.mktemp("startup") / "missing.toml"
    code, _, wall = run_onboard(missing)
    assert code == EXIT_CONFIG
    return wall


def assert_clean_error(code: int, err: str, wall_s: float, expected_code: int, *needles: str,
                       startup: float = 0.0) -> None:
    assert code == expected_code, err
    limit = DETECT_S * max(1.0, startup / IDLE_STARTUP_S)  # the pace this machine gives now
    assert wall_s - startup < limit, f"took {wall_s:.1f} s, start-up {startup:.1f} s (limit {limit:.1f} s)"
    assert "Traceback" not in err, err
    assert "rover-onboard: error:" in err
    for needle in needles:
        assert needle in err, (needle, err)


def test_silent_lrf_is_exit_3_naming_the_url(tmp_path, silent_listener, silent_pty, startup_s):
    code, err, wall = run_onboard(write_config(tmp_path, silent_listener, silent_pty))
    assert_clean_error(code, err, wall, EXIT_DEVICE, "lrf", silent_listener, "no SCIP reply",
                       startup=startup_s)


def test_silent_can_channel_is_exit_3_naming_the_channel(tmp_path, lrf_server, silent_pty, startup_s):
    code, err, wall = run_onboard(write_config(tmp_path, lrf_server.url, silent_pty))
    assert_clean_error(code, err, wall, EXIT_DEVICE, "can", silent_pty, "no SLCAN reply",
                       startup=startup_s)


def test_lrf_pty_given_as_the_can_channel_is_a_wrong_protocol(tmp_path, lrf_server, startup_s):
    sensor = ScipSensor(ScriptedLrf(ManualClock(1.0)))
    pty = PtyPort(tmp_path, "lrf", sensor.connect).start()
    try:
        code, err, wall = run_onboard(write_config(tmp_path, lrf_server.url, pty.path))
    finally:
        pty.stop()
    assert_clean_error(code, err, wall, EXIT_DEVICE, "can", pty.path, "bytes but no SLCAN reply",
                       startup=startup_s)


def test_slcan_adapter_given_as_the_lrf_is_a_wrong_protocol(tmp_path, silent_pty, startup_s):
    adapter = SlcanAdapter(CanBus())
    pty = PtyPort(tmp_path, "can", adapter.connect).start()
    try:
        code, err, wall = run_onboard(write_config(tmp_path, pty.path, silent_pty))
    finally:
        pty.stop()
    assert_clean_error(code, err, wall, EXIT_DEVICE, "lrf", pty.path, "bytes but no SCIP reply",
                       startup=startup_s)


def test_adapter_without_bus_traffic_ends_the_run_with_a_summary(tmp_path, lrf_server, startup_s):
    from estimator.onboard.results import load_summary

    adapter = SlcanAdapter(CanBus())  # an adapter that answers, on a bus where nothing talks
    pty = PtyPort(tmp_path, "can", adapter.connect).start()
    try:
        config = write_config(tmp_path, lrf_server.url, pty.path, extra="silence_s = 1.5\n")
        code, err, wall = run_onboard(config)
    finally:
        pty.stop()
    assert_clean_error(code, err, wall, EXIT_DEVICE, "no motor status frames", pty.path,
                       startup=startup_s)
    summary = load_summary(tmp_path / "out")
    assert summary["stopped_by"] == "device" and summary["plan_done"] is False
    assert summary["stopped_in"]["phase"] == "to_start"


def test_binary_config_is_exit_2(tmp_path, startup_s):
    path = tmp_path / "onboard.toml"
    path.write_bytes(bytes(range(256)) * 4)
    code, err, wall = run_onboard(path)
    assert_clean_error(code, err, wall, EXIT_CONFIG, str(path), "not a text file",
                       startup=startup_s)


def test_unwritable_output_folder_is_exit_2_before_any_device(tmp_path, silent_listener, silent_pty,
                                                              startup_s):
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    config = write_config(tmp_path, silent_listener, silent_pty)
    text = config.read_text(encoding="utf-8").replace(str(tmp_path / "out"), str(blocker / "out"))
    config.write_text(text, encoding="utf-8")
    code, err, wall = run_onboard(config)
    assert_clean_error(code, err, wall, EXIT_CONFIG, "[output]", str(blocker / "out"),
                       startup=startup_s)
    assert "SCIP" not in err, "the output folder is checked before the devices are opened"
