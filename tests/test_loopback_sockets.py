"""Every socket the console scripts open binds loopback by default: ``rover-gse`` live (its downlink and its
uplink) and ``rover-bench run`` in HIL (its recorder, command relay, emulators and the onboard it starts),
listed from /proc while they run (tests/sockets.py). ``rover-bench devices`` and ``rover-onboard`` are
listed in tests/estimator/onboard/test_uplink_security_live.py."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests.processes import child, script
from tests.sockets import children, exposed, inet_sockets


def _wait(cond, proc: subprocess.Popen, what: str, timeout_s: float = 120.0) -> None:
    end = time.monotonic() + timeout_s
    while not cond():
        assert proc.poll() is None, f"ended before {what}"
        assert time.monotonic() < end, f"no {what} in {timeout_s} s"
        time.sleep(0.1)


def test_rover_gse_live_binds_loopback_only(tmp_path):
    key = tmp_path / "command.key"
    key.write_text(bytes(range(3, 35)).hex())
    key.chmod(0o600)
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "XDG_STATE_HOME": str(tmp_path / "state")}
    cmd = [script("rover-gse"), "--listen", "127.0.0.1:0", "--rover", "127.0.0.1:9", "--key-file", str(key)]
    with child(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) as proc:
        line = proc.stdout.readline()
        assert "telemetry on 127.0.0.1:" in line, proc.stderr.read() if proc.poll() is not None else line
        sockets = inet_sockets(proc.pid)
        assert sockets and not exposed([proc.pid]), [str(s) for s in sockets]
        assert {s.proto for s in sockets} == {"udp"} and len(sockets) == 2, [str(s) for s in sockets]


def test_rover_gse_warns_when_it_listens_on_every_interface(tmp_path):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    cmd = [script("rover-gse"), "--listen", "0.0.0.0:0"]
    with child(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) as proc:
        assert "telemetry on 0.0.0.0:" in proc.stdout.readline()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    assert "--listen 0.0.0.0:0 is not a loopback address: other hosts can reach this socket" in err, err


@pytest.mark.slow
@pytest.mark.paced
def test_rover_bench_run_and_its_onboard_bind_loopback_only(tmp_path: Path):
    out = tmp_path / "run"
    cmd = [script("rover-bench"), "run", "slip_ramp", "--out", str(out)]
    with child(cmd, how=signal.SIGTERM, timeout_s=60, stdout=subprocess.DEVNULL,
               stderr=subprocess.PIPE) as proc:
        _wait(lambda: (out / "onboard" / "endpoints.json").exists(), proc, "onboard endpoints", 180)
        pids = [proc.pid, *children(proc.pid)]
        sockets = [s for pid in pids for s in inet_sockets(pid)]
        assert len(pids) >= 2 and sockets, (pids, [str(s) for s in sockets])
        assert not exposed(pids), [str(s) for s in sockets]
        assert {"tcp", "udp"} <= {s.proto for s in sockets}, [str(s) for s in sockets]
