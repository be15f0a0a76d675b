"""`rover-bench devices --lrf-port N --pty-dir DIR`: endpoints a config can name across restarts, as a
real device keeps its address and its udev name; found again by hokuyolx on the port and python-can's
slcan client on DIR/can after the devices are stopped and started again with the same flags."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from pathlib import Path

import can
import pytest
from hokuyolx import HokuyoLX
from hokuyolx.exceptions import HokuyoChecksumMismatch

from tests import processes

pytestmark = pytest.mark.paced

LINKS = ("lrf", "can", "amu")


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _pinned(port: int, pty_dir: Path):
    return processes.devices("--scenario", "flat_standing", "--lrf-port", str(port),
                             "--pty-dir", str(pty_dir))


def _hokuyolx_scan(port: int) -> int:
    """One GD over TCP with hokuyolx (a new session if a loaded machine splits a reply; see
    test_devices_live.py); the number of steps of the scan."""
    for attempt in range(3):
        laser = HokuyoLX(addr=("127.0.0.1", port), tsync=False, convert_time=False, timeout=3)
        try:
            return len(laser.get_dist()[1])
        except HokuyoChecksumMismatch:
            assert attempt < 2, "hokuyolx failed three sessions in a row"
        finally:
            laser.close()
    raise AssertionError("unreachable")


def _slcan_amu_frame(channel: Path) -> None:
    """Open DIR/can with python-can's slcan interface, start the AMU and wait for its first frame."""
    bus = can.Bus(interface="slcan", channel=str(channel), bitrate=1_000_000, sleep_after_open=0)
    try:
        bus.send(can.Message(arbitration_id=0x050, data=b"\x01\x01", is_extended_id=False))
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            msg = bus.recv(timeout=0.5)
            if msg is not None and msg.arbitration_id == 0x041:
                return
        raise AssertionError(f"no AMU frame on {channel}")
    finally:
        bus.shutdown()


def _check_links(endpoints: dict, pty_dir: Path) -> None:
    assert endpoints["lrf_pty"] == str(pty_dir / "lrf") and endpoints["can_pty"] == str(pty_dir / "can")
    assert endpoints["amu_pty"] == str(pty_dir / "amu") and endpoints["pty_dir"] == str(pty_dir)
    for name in LINKS:
        target = os.readlink(pty_dir / name)
        assert target.startswith("/dev/pts/") and target == endpoints["pty_devices"][f"{name}_pty"]
    assert sorted(p.name for p in pty_dir.iterdir()) == sorted(LINKS), "no temporary link is left"


def test_a_restart_with_the_same_flags_is_found_again_by_the_same_names(tmp_path):
    port = _free_port()
    for how in (signal.SIGINT, signal.SIGTERM):
        with _pinned(port, tmp_path) as (proc, endpoints):
            assert endpoints["lrf_tcp"] == f"socket://127.0.0.1:{port}"
            _check_links(endpoints, tmp_path)
            assert _hokuyolx_scan(port) == 761
            _slcan_amu_frame(tmp_path / "can")
            proc.send_signal(how)
            assert proc.wait(timeout=15) == 0
        assert list(tmp_path.iterdir()) == [], "the links are removed on stop"


def test_links_a_killed_start_left_are_replaced_by_the_next(tmp_path):
    with _pinned(0, tmp_path) as (proc, _):
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=15)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(LINKS), "a killed process cleans nothing"
    with _pinned(0, tmp_path) as (proc, endpoints):
        _check_links(endpoints, tmp_path)
        _slcan_amu_frame(tmp_path / "can")
    assert list(tmp_path.iterdir()) == []


def test_a_link_someone_else_repointed_is_left_on_stop(tmp_path):
    with _pinned(0, tmp_path) as (proc, _):
        (tmp_path / "can").unlink()
        (tmp_path / "can").symlink_to("/dev/null")
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["can"] and os.readlink(tmp_path / "can") == "/dev/null"


def _refused(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([processes.script("rover-bench"), "devices", *args],
                          capture_output=True, text=True, timeout=60)


def test_a_port_in_use_is_refused_naming_it(tmp_path):
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen(1)
        port = holder.getsockname()[1]
        done = _refused("--lrf-port", str(port), "--pty-dir", str(tmp_path))
    assert done.returncode == 2, done.stderr
    assert f"--lrf-port {port}: TCP port {port} on 127.0.0.1 is in use" in done.stderr
    assert "choose another port" in done.stderr and done.stdout == ""
    assert list(tmp_path.iterdir()) == []


def test_a_missing_or_non_folder_pty_dir_is_refused_naming_it(tmp_path):
    missing = tmp_path / "nowhere"
    done = _refused("--pty-dir", str(missing))
    assert done.returncode == 2 and f"--pty-dir {missing}: does not exist" in done.stderr, done.stderr
    a_file = tmp_path / "file"
    a_file.write_text("")
    done = _refused("--pty-dir", str(a_file))
    assert done.returncode == 2 and f"--pty-dir {a_file}: is not a folder" in done.stderr, done.stderr
    assert not missing.exists()


def test_a_bad_port_number_is_a_usage_error():
    done = _refused("--lrf-port", "70000")
    assert done.returncode == 2 and "70000" in done.stderr
