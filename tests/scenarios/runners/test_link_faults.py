"""Link faults through the run's relay, on real UDP sockets: the onboard's downlink dropped or
reordered before the recorder and the ground tools, ground commands delayed on the way up."""

from __future__ import annotations

import json
import math
import socket
import threading
import time

import pytest

from firmware_sim.fault_plan import FaultEvent, FaultPlan
from scenarios.runners.link import ENDPOINTS_FILE, RunLink

N = 1000


def _plan(**fields) -> FaultPlan:
    plan = FaultPlan([FaultEvent(target="link", start_s=0.0, **fields)], seed=11)
    plan.arm(0.0)
    return plan


def _udp(timeout_s: float = 1.0) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)  # as rover-gse's
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(timeout_s)
    return sock


def _address(endpoint: str) -> tuple[str, int]:
    host, port = endpoint.rsplit(":", 1)
    return host, int(port)


def _receive_all(sock: socket.socket, quiet_s: float = 1.0) -> list[bytes]:
    sock.settimeout(quiet_s)
    out = []
    while True:
        try:
            out.append(sock.recv(4096))
        except TimeoutError:
            return out


def _downlink(tmp_path, plan: FaultPlan) -> tuple[list[int], RunLink]:
    """Send N numbered datagrams as the onboard would; the numbers the ground tool got, in order."""
    ground, onboard = _udp(), _udp()
    link = RunLink(tmp_path, "link_faults", [ground.getsockname()])
    try:
        assert link.use_faults(plan, lambda: 1.0)
        assert len(link.onboard_send_to) == 1, "the onboard sends to the recorder alone, which relays"
        recorder = _address(link.onboard_send_to[0])
        received: list[bytes] = []
        reader = threading.Thread(target=lambda: received.extend(_receive_all(ground)), name="ground")
        reader.start()
        for i in range(N):
            onboard.sendto(f"dg{i:05d}".encode(), recorder)
            if i % 5 == 4:
                time.sleep(0.002)  # bursts of a telemetry rate, not a flood of the loopback's buffers
        reader.join()
        got = [int(d[2:]) for d in received]
        assert link.received == len(got), "the recorder saw what the ground tool saw"
    finally:
        link.close()
        ground.close()
        onboard.close()
    return got, link


def test_dropped_datagrams_follow_the_rate_and_are_the_plans_draws(tmp_path):
    rate = 0.2
    plan = _plan(kind="drop", rate=rate, duration_s=100.0)
    got, _ = _downlink(tmp_path, plan)
    fault = plan.faults[0]
    expected = [i for i in range(N) if not plan.hit(fault, i)]
    assert got == expected
    dropped = fault.effects["datagrams_dropped"]
    assert dropped == N - len(got)
    sigma = math.sqrt(N * rate * (1 - rate))
    assert abs(dropped - N * rate) < 4 * sigma, (dropped, N * rate, sigma)


def test_reordered_datagrams_come_right_after_the_next_one(tmp_path):
    plan = _plan(kind="reorder", rate=0.1, duration_s=100.0)
    got, _ = _downlink(tmp_path, plan)
    assert sorted(got) == list(range(N)), "a reordered datagram is late, never lost"
    swaps = [j for j in range(1, len(got)) if got[j] < got[j - 1]]
    assert all(got[j] == got[j - 1] - 1 for j in swaps), "held back behind exactly one datagram"
    reordered = plan.faults[0].effects["datagrams_reordered"]
    assert len(swaps) == reordered
    sigma = math.sqrt(N * 0.1 * 0.9)
    assert abs(reordered - N * 0.1) < 5 * sigma


def test_no_link_fault_leaves_the_downlink_direct(tmp_path):
    ground = _udp()
    link = RunLink(tmp_path, "link_faults", [ground.getsockname()])
    try:
        plan = FaultPlan([FaultEvent(target="world", kind="rock_impact", spike_deg=2.0)])
        assert not link.use_faults(plan, lambda: 0.0)
        assert len(link.onboard_send_to) == 2 and link.link_faults is None
    finally:
        link.close()
        ground.close()


@pytest.mark.parametrize("speed", [1.0, 2.0])
def test_a_delayed_command_arrives_delay_s_later(tmp_path, speed):
    delay_s = 0.6
    now = [1.0]
    plan = _plan(kind="uplink_delay", delay_s=delay_s, duration_s=5.0)
    onboard_port, ground = _udp(3.0), _udp()
    (tmp_path / "onboard").mkdir()
    (tmp_path / "onboard" / ENDPOINTS_FILE).write_text(
        json.dumps({"command": f"127.0.0.1:{onboard_port.getsockname()[1]}"}), encoding="utf-8")
    link = RunLink(tmp_path, "link_faults")
    try:
        link.use_faults(plan, lambda: now[0], speed=speed)
        relay = link.relay.getsockname()
        sent = time.monotonic()
        ground.sendto(b"cmd-delayed", relay)
        assert onboard_port.recv(64) == b"cmd-delayed"
        waited = time.monotonic() - sent
        assert delay_s / speed - 0.02 <= waited < delay_s / speed + 0.25, waited
        now[0] = 6.0  # the fault has ended
        sent = time.monotonic()
        ground.sendto(b"cmd-prompt", relay)
        assert onboard_port.recv(64) == b"cmd-prompt"
        assert time.monotonic() - sent < 0.2
        assert plan.faults[0].effects["commands_delayed"] == 1
        assert link.commands_relayed == 2
    finally:
        link.close()
        ground.close()
        onboard_port.close()
