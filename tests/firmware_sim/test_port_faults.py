"""Port-level faults on the ports themselves (firmware_sim/port_faults.py): a TCP reset that the host sees
as ECONNRESET while the server keeps listening, a pty unplugged and plugged back under its name (the
host's fd hung up, the adapter power-cycled), each driven by a fault plan ticked in simulated time."""

from __future__ import annotations

import errno
import os
import socket
import time

import pytest
import serial

from firmware_sim.can.bus import CanBus
from firmware_sim.can.slcan_adapter import SlcanAdapter
from firmware_sim.fault_plan import FaultEvent, FaultPlan
from firmware_sim.port_faults import LRF_BOOT_S, PortFaults
from firmware_sim.ports import PtyPort, TcpServer


class Echo:
    """A session that answers every chunk with itself."""

    def __init__(self, write) -> None:
        self.write = write

    def feed(self, data: bytes) -> None:
        self.write(data)

    def close(self) -> None:
        pass


def _wait(predicate, timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.002)
    return predicate()


@pytest.fixture
def tcp():
    server = TcpServer(Echo, port=0, name="lrf").start()
    yield server
    server.stop()


@pytest.fixture
def can_port(tmp_path):
    adapter = SlcanAdapter(CanBus())
    port = PtyPort(tmp_path, "can", adapter.connect, absent_bytes=2048, link_name="can").start()
    yield adapter, port
    port.stop()


def _connect(server: TcpServer) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=2)
    sock.sendall(b"hi")
    assert sock.recv(2) == b"hi"
    return sock


def test_a_tcp_reset_is_a_connection_reset_and_the_server_keeps_listening(tcp):
    plan = FaultPlan([FaultEvent(target="lrf", kind="tcp_reset", start_s=1.0)])
    faults = PortFaults(plan, tcp, None, None)
    plan.arm(0.0)
    first, second = _connect(tcp), _connect(tcp)
    for t in (0.5, 0.999):
        plan.tick(t)
        faults.tick(t)
    time.sleep(0.05)
    first.sendall(b"still")
    assert first.recv(5) == b"still", "nothing before start_s"
    plan.tick(1.0)
    faults.tick(1.0)
    for sock in (first, second):
        with pytest.raises(ConnectionResetError) as caught:
            sock.recv(16)
        assert caught.value.errno == errno.ECONNRESET
        sock.close()
    assert _wait(lambda: plan.report()[0]["effects"] == {"connections_reset": 2})
    with _connect(tcp):
        pass
    faults.tick(5.0)
    assert plan.report()[0]["effects"] == {"connections_reset": 2}, "a one-shot fault acts once"


def test_a_reset_with_no_host_connected_counts_none(tcp):
    plan = FaultPlan([FaultEvent(target="lrf", kind="tcp_reset")])
    faults = PortFaults(plan, tcp, None, None)
    plan.arm(0.0)
    faults.tick(0.0)
    assert _wait(lambda: plan.report()[0]["effects"] == {"connections_reset": 0})


def test_an_unplugged_adapter_vanishes_hangs_up_its_host_and_returns_power_cycled(can_port, tmp_path):
    adapter, port = can_port
    link = tmp_path / "can"
    plan = FaultPlan([FaultEvent(target="can", kind="unplug", start_s=2.0, duration_s=1.0)])
    faults = PortFaults(plan, None, None, port, adapter.power_cycle)
    plan.arm(0.0)
    host = serial.Serial(str(link), timeout=0.5)
    host.write(b"S8\rO\r")
    assert host.read(2) == b"\r\r" and adapter.is_open
    faults.tick(1.99)
    assert os.path.lexists(link)
    faults.tick(2.0)
    assert _wait(lambda: not os.path.lexists(link)), "the link goes with the device"
    assert not adapter.is_open and adapter.bitrate is None, "the adapter lost power"
    with pytest.raises(serial.SerialException):
        host.read(1)
    host.close()
    faults.tick(2.999)
    assert not os.path.lexists(link)
    faults.tick(3.0)
    assert _wait(lambda: os.path.lexists(link)), "the device enumerates again under its name"
    with serial.Serial(str(link), timeout=0.5) as again:
        again.write(b"O\r")
        assert again.read(1) == b"\x07", "the channel needs its bit rate and O again"
        again.write(b"S8\rO\rV\r")
        assert again.read(8) == b"\r\rV1013\r"
    assert plan.report()[0]["effects"] == {"pty_closed": 1, "pty_reopened": 1}


def test_an_lrf_reboot_without_a_sensor_hook_takes_the_links_for_the_boot_time(tcp, tmp_path):
    port = PtyPort(tmp_path, "lrf", Echo, absent_bytes=4096, link_name="lrf").start()
    try:
        plan = FaultPlan([FaultEvent(target="lrf", kind="reboot", start_s=1.0)])
        faults = PortFaults(plan, tcp, port, None)
        plan.arm(0.0)
        sock = _connect(tcp)
        faults.tick(1.0)
        with pytest.raises(ConnectionResetError):
            sock.recv(4)
        sock.close()
        assert _wait(lambda: not os.path.lexists(tmp_path / "lrf"))
        assert _wait(lambda: _refused(tcp.port)), "no listening while it boots"
        faults.tick(1.0 + LRF_BOOT_S - 0.001)
        assert not os.path.lexists(tmp_path / "lrf")
        faults.tick(1.0 + LRF_BOOT_S)
        assert _wait(lambda: os.path.lexists(tmp_path / "lrf"))
        assert _wait(lambda: not _refused(tcp.port))
        with _connect(tcp):
            pass
        assert plan.report()[0]["effects"] == {"connections_reset": 1, "pty_closed": 1, "pty_reopened": 1}
    finally:
        port.stop()


def _refused(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=1).close()
    except (ConnectionRefusedError, ConnectionResetError):  # reset: a connect racing the listening's end
        return True
    return False


def test_a_sensor_that_says_when_it_reboots_sets_the_boot_time(tcp, tmp_path):
    class Sensor:
        def __init__(self) -> None:
            self.on_reboot: list = []

    sensor = Sensor()
    plan = FaultPlan([FaultEvent(target="lrf", kind="reboot", start_s=0.0)])
    faults = PortFaults(plan, tcp, None, None, sensor=sensor)
    plan.arm(0.0)
    faults.tick(0.5)
    assert not _refused(tcp.port), "the sensor's hook decides, not the onset"
    sensor.on_reboot[0](0.0, 4.0)
    assert _wait(lambda: _refused(tcp.port))
    faults.tick(3.9)
    assert _refused(tcp.port)
    faults.tick(4.0)
    assert _wait(lambda: not _refused(tcp.port))


def test_unplugging_again_and_again_leaves_no_descriptor_behind(can_port, tmp_path):
    adapter, port = can_port
    plan = FaultPlan()
    faults = PortFaults(plan, None, None, port, adapter.power_cycle)
    plan.arm(0.0)
    link = tmp_path / "can"

    def cycle(t_s: float) -> None:
        plan.inject(FaultEvent(target="can", kind="unplug", duration_s=0.5), t_s)
        faults.tick(t_s)
        assert _wait(lambda: not os.path.lexists(link))
        faults.tick(t_s + 0.5)
        assert _wait(lambda: os.path.lexists(link))
        with serial.Serial(str(link), timeout=0.5) as host:
            host.write(b"V\r")
            assert host.read(6) == b"V1013\r"

    cycle(0.0)
    before = len(os.listdir("/proc/self/fd"))
    for n in range(1, 21):
        cycle(float(n))
    assert len(os.listdir("/proc/self/fd")) == before
    assert port.unplugs == 21
    assert all(f["effects"] == {"pty_closed": 1, "pty_reopened": 1} for f in plan.report())
