"""`rover-bench devices --fault FILE` and its control port, as a user runs them: port-level faults seen by
plain clients (a socket on the LRF's TCP port, pyserial on the ptys, python-can's slcan on the adapter),
faults injected by hand while the devices run, and the last JSON line saying what each fault did."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

import can
import pytest
import serial

from estimator.protocols.motors import TiltCommand, encode_motor
from tests import processes
from tests.devices import scip_reply

pytestmark = pytest.mark.paced

TOLERANCE_S = 0.25
"""A fault's edges as a host sees them: a pass of the devices' loop and a poll of the client, on a loaded
machine beside other test runs."""


class Control:
    """A client of the control port: one line out, one line back."""

    def __init__(self, endpoint: str) -> None:
        host, port = endpoint.split(":")
        self.sock = socket.create_connection((host, int(port)), timeout=5)
        self.file = self.sock.makefile("rw", encoding="utf-8", newline="\n")

    def __call__(self, line: str) -> str:
        self.file.write(line + "\n")
        self.file.flush()
        return self.file.readline().rstrip("\n")

    def time(self) -> float:
        return float(self("time"))

    def close(self) -> None:
        self.file.close()
        self.sock.close()


def _fault_file(folder: Path, text: str) -> Path:
    path = folder / "faults.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _lrf(endpoints: dict) -> socket.socket:
    host, port = endpoints["lrf_tcp"].removeprefix("socket://").split(":")
    return socket.create_connection((host, int(port)), timeout=5)


def _stop(proc: subprocess.Popen) -> dict:
    """SIGTERM; the exit code is 0 and the last stdout line is the report."""
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0
    last = json.loads(out.strip().splitlines()[-1])
    assert last["stopped"] is True and last["stopped_by"] == "SIGTERM"
    return last


def _edges(control: Control, link: Path, timeout_s: float = 15.0) -> tuple[float, float]:
    """The simulated times at which a link was first seen gone, then first seen back."""
    gone = back = None
    deadline = time.monotonic() + timeout_s
    while back is None and time.monotonic() < deadline:
        t_s, present = control.time(), os.path.lexists(link)
        if gone is None and not present:
            gone = t_s
        elif gone is not None and present:
            back = t_s
        time.sleep(0.005)
    assert gone is not None and back is not None, f"{link}: gone at {gone}, back at {back}"
    return gone, back


def test_a_tcp_reset_injected_by_hand_resets_the_client_and_a_new_connection_works():
    with processes.devices("--scenario", "flat_standing") as (proc, endpoints):
        control = Control(endpoints["control"])
        try:
            with _lrf(endpoints) as client:
                assert scip_reply(client, b"VV\n").startswith(b"VV\n00P\n")
                answer = control('fault {"target": "lrf", "kind": "tcp_reset"}')
                assert answer.startswith("ok index 0 begins at "), answer
                with pytest.raises(ConnectionResetError):
                    client.settimeout(5)
                    client.recv(64)
            with _lrf(endpoints) as again:
                assert scip_reply(again, b"VV\n").startswith(b"VV\n00P\n"), "the server keeps listening"
            report = json.loads(control("faults"))
            assert [(f["kind"], f["effects"]) for f in report] == [("tcp_reset", {"connections_reset": 1})]
        finally:
            control.close()
        last = _stop(proc)
    assert last["faults"] == report


def test_an_unplugged_adapter_vanishes_for_its_duration_and_needs_o_again(tmp_path):
    faults = _fault_file(tmp_path, '[[faults]]\ntarget = "can"\nkind = "unplug"\nstart_s = 3.0\n'
                                   'duration_s = 1.5\n')
    with processes.devices("--fault", str(faults), "--fault-origin", "power-on") as (proc, endpoints):
        link = Path(endpoints["can_pty"])
        control = Control(endpoints["control"])
        try:
            assert endpoints["fault_origin"] == "power-on" and endpoints["faults_scheduled"] == 1
            host = serial.Serial(str(link), timeout=0.5)
            host.write(b"S8\rO\r")
            assert host.read(2) == b"\r\r"
            gone, back = _edges(control, link)
            with pytest.raises(serial.SerialException):
                host.read(64)
            host.close()
            with serial.Serial(str(link), timeout=0.5) as replugged:
                replugged.reset_input_buffer()
                replugged.write(b"O\r")
                assert replugged.read(1) == b"\x07", "a power-cycled adapter has no bit rate set"
            bus = can.Bus(interface="slcan", channel=str(link), bitrate=1_000_000, sleep_after_open=0)
            try:
                bus.send(can.Message(arbitration_id=0x050, data=b"\x01\x01", is_extended_id=False))
                ids = _ids(bus)
            finally:
                bus.shutdown()
            assert 0x041 in ids, "the AMU's frames come again once the host opens the channel"
        finally:
            control.close()
        last = _stop(proc)
    assert abs(gone - 3.0) < TOLERANCE_S and abs(back - gone - 1.5) < TOLERANCE_S, (gone, back)
    assert last["faults"][0]["effects"] == {"pty_closed": 1, "pty_reopened": 1}


def _ids(bus: can.BusABC, timeout_s: float = 5.0) -> set[int]:
    """The frame IDs heard until the AMU's 0x041 comes (or the timeout)."""
    ids: set[int] = set()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and 0x041 not in ids:
        msg = bus.recv(timeout=0.5)
        if msg is not None:
            ids.add(msg.arbitration_id)
    return ids


def test_an_lrf_pty_reopen_hangs_up_the_host_and_the_same_name_answers_again():
    with processes.devices("--scenario", "flat_standing") as (proc, endpoints):
        link = Path(endpoints["lrf_pty"])
        control = Control(endpoints["control"])
        try:
            host = serial.Serial(str(link), timeout=1)
            host.write(b"VV\n")
            assert host.read_until(b"\n\n").startswith(b"VV\n00P\n")
            answer = control('fault {target = "lrf", kind = "pty_reopen", start_s = 0.5, duration_s = 1.0}')
            assert answer.startswith("ok index 0 begins at "), answer
            begin = float(answer.rsplit(" ", 1)[1])
            gone, back = _edges(control, link)
            with pytest.raises(serial.SerialException):
                host.read(64)
            host.close()
            with serial.Serial(str(link), timeout=1) as again:
                again.write(b"VV\n")
                assert again.read_until(b"\n\n").startswith(b"VV\n00P\n")
        finally:
            control.close()
        last = _stop(proc)
    assert abs(gone - begin) < TOLERANCE_S and abs(back - gone - 1.0) < TOLERANCE_S, (begin, gone, back)
    assert last["faults"][0]["effects"] == {"pty_closed": 1, "pty_reopened": 1}


def test_the_file_s_faults_wait_for_the_first_command_by_default(tmp_path):
    faults = _fault_file(tmp_path, '[[faults]]\ntarget = "lrf"\nkind = "tcp_reset"\nstart_s = 0.5\n')
    with processes.devices("--fault", str(faults)) as (proc, endpoints):
        control = Control(endpoints["control"])
        try:
            assert endpoints["fault_origin"] == "first-command"
            with _lrf(endpoints) as client:
                time.sleep(1.0)
                assert control("origin").startswith("origin none") and control("faults") == "[]"
                assert scip_reply(client, b"VV\n").startswith(b"VV\n00P\n"), "nothing before the origin"
                bus = can.Bus(interface="slcan", channel=endpoints["can_pty"], bitrate=1_000_000,
                              sleep_after_open=0)
                try:
                    frame = encode_motor(TiltCommand(90.0, 5.0))
                    bus.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data,
                                         is_extended_id=False))
                    deadline = time.monotonic() + 5
                    while control("origin").startswith("origin none") and time.monotonic() < deadline:
                        time.sleep(0.01)
                finally:
                    bus.shutdown()
                origin = float(control("origin").split()[1])
                with pytest.raises(ConnectionResetError):
                    client.settimeout(5)
                    client.recv(64)
                reset_seen = control.time()
        finally:
            control.close()
        last = _stop(proc)
    assert last["origin_s"] == pytest.approx(origin)
    assert last["faults"][0]["begin_s"] == pytest.approx(origin + 0.5, abs=1e-6)
    assert 0.5 - TOLERANCE_S < reset_seen - origin < 0.5 + TOLERANCE_S + 0.2, (origin, reset_seen)


def _refused(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([processes.script("rover-bench"), "devices", *args],
                          capture_output=True, text=True, timeout=60)


def test_a_bad_fault_file_is_refused_naming_each_problem_before_any_port_opens(tmp_path):
    faults = _fault_file(tmp_path, '[[faults]]\ntarget = "lrf"\nkind = "melt"\n\n'
                                   '[[faults]]\ntarget = "can"\nkind = "unplug"\n')
    pty_dir = tmp_path / "ptys"
    pty_dir.mkdir()
    done = _refused("--fault", str(faults), "--pty-dir", str(pty_dir))
    assert done.returncode == 2 and done.stdout == "", done.stderr
    assert f"{faults}: faults[0].kind: 'melt' is not a fault of lrf" in done.stderr
    assert f"{faults}: faults[1].duration_s: missing: can.unplug needs duration_s" in done.stderr
    assert list(pty_dir.iterdir()) == [], "no port was opened"
    link = ('[[faults]]\ntarget = "lrf"\nkind = "tcp_reset"\n\n'
            '[[faults]]\ntarget = "link"\nkind = "drop"\nrate = 0.1\n')
    wheel = '[[faults]]\ntarget = "wheels"\nkind = "stall"\nduration_s = 1.0\nwheel = "nose"\n'
    for text, expected in ((link, "faults[1].target: 'link': link.drop acts on a run's telemetry link"),
                           (wheel, "faults[0].wheel: 'nose' is not a wheel of this rover"),
                           ("faults = 3\n", "faults: expected an array of tables"),
                           ("[[faults]\n", "not a TOML file"), ("seed = 1\n", "seed: unknown key")):
        faults.write_text(text, encoding="utf-8")
        done = _refused("--fault", str(faults))
        assert done.returncode == 2 and expected in done.stderr and str(faults) in done.stderr, done.stderr
    done = _refused("--fault", str(tmp_path / "missing.toml"))
    assert done.returncode == 2 and "missing.toml: cannot read" in done.stderr, done.stderr


def test_the_control_port_refuses_what_it_cannot_do_and_keeps_serving():
    with processes.devices("--scenario", "flat_standing") as (proc, endpoints):
        control = Control(endpoints["control"])
        try:
            assert control("fault").startswith("error: fault: give one fault")
            assert control("fault {not json").startswith("error: fault: not a JSON object or a TOML")
            assert control('fault {"target": "amu", "kind": "bias"}') == (
                "error: fault.duration_s: missing: amu.bias needs duration_s; "
                "fault.bias_deg: missing: amu.bias needs bias_deg")
            assert control('fault {"target": "wheels", "kind": "stall", "duration_s": 1, "wheel": "nose"}'
                           ).startswith("error: fault.wheel: 'nose' is not a wheel of this rover")
            assert control("reboot please").startswith("error: unknown command 'reboot'")
            assert control("help").startswith("commands: fault {table}, faults")
            t0 = control.time()
            time.sleep(0.3)
            assert control.time() > t0
            assert control("faults") == "[]"
        finally:
            control.close()
        last = _stop(proc)
    assert last["faults"] == []



def _accepts(endpoints: dict) -> bool:
    try:
        _lrf(endpoints).close()
    except (ConnectionRefusedError, ConnectionResetError):  # reset: a connect racing the listening's end
        return False
    return True


def _returns(endpoints: dict, control: Control, link: Path, timeout_s: float = 10.0) -> tuple[float, float]:
    """The simulated times at which the LRF's server accepts again and its pty link is back."""
    tcp = pty = None
    deadline = time.monotonic() + timeout_s
    while (tcp is None or pty is None) and time.monotonic() < deadline:
        t_s = control.time()
        if pty is None and os.path.lexists(link):
            pty = t_s
        if tcp is None and _accepts(endpoints):
            tcp = t_s
        time.sleep(0.005)
    assert tcp is not None and pty is not None, (tcp, pty)
    return tcp, pty


def test_an_lrf_reboot_drops_its_connections_and_links_while_it_boots():
    with processes.devices("--scenario", "flat_standing") as (proc, endpoints):
        link = Path(endpoints["lrf_pty"])
        control = Control(endpoints["control"])
        try:
            with _lrf(endpoints) as client:
                assert scip_reply(client, b"VV\n").startswith(b"VV\n00P\n")
                answer = control('fault {"target": "lrf", "kind": "reboot", "start_s": 0.5}')
                begin = float(answer.rsplit(" ", 1)[1])
                with pytest.raises(ConnectionResetError):
                    client.settimeout(5)
                    client.recv(64)
            reset_seen = control.time()
            deadline = time.monotonic() + 1.0  # the pty goes on its own port's thread, at the same tick
            while os.path.lexists(link) and time.monotonic() < deadline:
                time.sleep(0.005)
            assert not os.path.lexists(link) and not _accepts(endpoints), "gone while the sensor boots"
            tcp_back, pty_back = _returns(endpoints, control, link)
            with _lrf(endpoints) as again:
                assert b"LASR:OFF" in scip_reply(again, b"II\n"), "the sensor came back from its reboot"
            report = json.loads(control("faults"))
        finally:
            control.close()
        last = _stop(proc)
    assert abs(reset_seen - begin) < TOLERANCE_S, (begin, reset_seen)
    ready = begin + 1.5  # ScipSensorConfig.boot_s
    assert abs(tcp_back - ready) < TOLERANCE_S, (begin, tcp_back)
    assert abs(pty_back - ready) < TOLERANCE_S, (begin, pty_back)
    effects = report[0]["effects"]
    assert {k: effects.get(k) for k in ("connections_reset", "pty_closed", "pty_reopened")} == {
        "connections_reset": 1, "pty_closed": 1, "pty_reopened": 1}, effects
    assert last["faults"][0]["effects"] == effects


def test_a_control_port_in_use_or_equal_to_the_lrf_port_is_refused():
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen(1)
        port = holder.getsockname()[1]
        done = _refused("--control-port", str(port))
    assert done.returncode == 2, done.stderr
    assert f"--control-port {port}: TCP port {port} on 127.0.0.1 is in use" in done.stderr
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        free = probe.getsockname()[1]
    done = _refused("--lrf-port", str(free), "--control-port", str(free))
    assert done.returncode == 2 and "the same port as --lrf-port" in done.stderr, done.stderr
