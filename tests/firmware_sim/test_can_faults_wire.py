"""Scheduled CAN faults as a host sees them on the wire: the adapter on a pty, read by python-can's slcan."""

from __future__ import annotations

import time

import can
import serial

from estimator.protocols.motors import TiltStatus, decode_motor
from estimator.protocols.slcan import CanFrame
from firmware_sim.backends import ConstantAmu, IdealTilt, IdealWheels, ScriptedLrf
from firmware_sim.devices import Backends, DeviceSet, DeviceSetConfig
from firmware_sim.fault_plan import FaultEvent, FaultPlan
from firmware_sim.pacer import Pacer

BEGIN_S, DURATION_S = 0.6, 0.6


def devices_with(plan: FaultPlan, clock, folder):
    backends = Backends(ScriptedLrf(clock), ConstantAmu(clock), tilt=IdealTilt(clock),
                        wheels=IdealWheels(clock))
    dev = DeviceSet(folder, backends, DeviceSetConfig(lrf_tcp_port=0, amu_pty=False), fault_plan=plan)
    return dev, dev.start(), Pacer(dev.tick, clock).start()


def test_python_can_gets_no_frame_of_a_bus_off_window(wall_clock, tmp_path):
    plan = FaultPlan([FaultEvent(target="can", kind="bus_off", start_s=BEGIN_S, duration_s=DURATION_S)])
    dev, endpoints, pacer = devices_with(plan, wall_clock, tmp_path)
    bus = can.Bus(interface="slcan", channel=endpoints["can_pty"], bitrate=1000000, sleep_after_open=0)
    try:
        plan.arm(wall_clock())
        origin = plan.origin_s
        status_s = []
        deadline = time.monotonic() + BEGIN_S + DURATION_S + 0.8
        while time.monotonic() < deadline:
            msg = bus.recv(timeout=0.1)
            if msg is not None and msg.arbitration_id == 0x101:
                message = decode_motor(CanFrame(msg.arbitration_id, bytes(msg.data)))
                assert isinstance(message, TiltStatus)
                status_s.append(message.t_ms / 1000.0 - origin)
    finally:
        bus.shutdown()
        pacer.stop()
        dev.stop()
    shown = [round(t, 3) for t in status_s]
    assert any(t < BEGIN_S for t in status_s) and any(t >= BEGIN_S + DURATION_S for t in status_s), shown
    assert not any(BEGIN_S + 0.001 < t < BEGIN_S + DURATION_S - 0.001 for t in status_s), shown
    assert plan.faults[0].effects["frames_silenced"] >= 5 * 25, plan.report()


def flag_replies(data: bytes) -> list[bytes]:
    """The complete F answers among frame lines."""
    return [line for line in data.split(b"\r")[:-1] if line.startswith(b"F")]


def test_the_status_flags_on_the_wire_during_and_after_bus_off(wall_clock, tmp_path):
    plan = FaultPlan([FaultEvent(target="can", kind="bus_off", start_s=0.3, duration_s=0.7)])
    dev, endpoints, pacer = devices_with(plan, wall_clock, tmp_path)
    port = serial.Serial(endpoints["can_pty"], timeout=0.05)
    try:
        port.write(b"S8\rO\r")
        plan.arm(wall_clock())
        time.sleep(0.6)
        port.reset_input_buffer()
        port.write(b"F\r")
        during = port.read_until(b"\r", 64)
        time.sleep(0.7)
        port.reset_input_buffer()
        port.write(b"F\rF\r")
        after = b""
        while len(flag_replies(after)) < 2:
            chunk = port.read(4096)
            assert chunk, after
            after += chunk
    finally:
        port.close()
        pacer.stop()
        dev.stop()
    assert during == b"FA4\r"
    assert flag_replies(after) == [b"FA4", b"F00"]  # the latched flags once, then clear (frames between)


def test_frames_lost_while_no_host_reads_are_counted_and_flagged(wall_clock, tmp_path):
    dev, endpoints, pacer = devices_with(FaultPlan(), wall_clock, tmp_path)
    try:
        with serial.Serial(endpoints["can_pty"], timeout=0.05) as port:
            port.write(b"S8\rO\r")  # then the host goes away, leaving the channel open
            port.read_until(b"\r\r", 16)
        deadline = time.monotonic() + 5.0
        while dev.adapter.frames_lost == 0 and time.monotonic() < deadline:
            time.sleep(0.05)  # the adapter's FIFO (2 kB, no host) fills in about 0.2 s
        assert dev.adapter.frames_lost > 0 and dev.adapter.sent_to_host > 0
        with serial.Serial(endpoints["can_pty"], timeout=0.05) as port:
            port.write(b"F\r")
            seen = b""
            while len(flag_replies(seen)) < 1:
                chunk = port.read(4096)
                assert chunk, seen
                seen += chunk
    finally:
        pacer.stop()
        dev.stop()
    assert int(flag_replies(seen)[0][1:], 16) & 0x01  # RX FIFO full: frames were lost
