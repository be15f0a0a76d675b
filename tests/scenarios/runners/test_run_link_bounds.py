"""The run link's queues are bounded: commands held back by an uplink-delay fault stay under
MAX_DELAYED_BYTES (the rest dropped and counted), and without a key the recorder still refuses nothing
and records what came (the in-process onboard's untagged downlink)."""

from __future__ import annotations

import json
import socket
import time

from estimator.protocols.telemetry.examples import pkt
from scenarios.runners import link as run_link
from scenarios.runners.link import ENDPOINTS_FILE, RunLink
from tests.scenarios.runners.test_link_faults import _plan


def test_a_flood_while_the_uplink_is_delayed_is_held_to_a_bound_and_counted(tmp_path, monkeypatch):
    monkeypatch.setattr(run_link, "MAX_DELAYED_BYTES", 10_000)
    onboard = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    onboard.bind(("127.0.0.1", 0))
    (tmp_path / "onboard").mkdir()
    (tmp_path / "onboard" / ENDPOINTS_FILE).write_text(
        json.dumps({"command": f"127.0.0.1:{onboard.getsockname()[1]}"}), encoding="utf-8")
    link = RunLink(tmp_path, "bounds")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        link.use_faults(_plan(kind="uplink_delay", delay_s=30.0, duration_s=60.0), lambda: 1.0)
        for _ in range(30):
            tx.sendto(bytes(1000), link.relay.getsockname())       # 30 kB, 10 kB may wait
            time.sleep(0.005)
        deadline = time.monotonic() + 20
        while link.commands_dropped < 20 and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.2)
        assert link.commands_dropped == 20 and link._delayed_bytes == 10_000 and link.commands_relayed == 0
    finally:
        tx.close()
        link.close()
        onboard.close()


def test_without_a_key_the_recorder_records_the_downlink_unchecked(tmp_path):
    link = RunLink(tmp_path, "bounds")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        host, port = link.onboard_send_to[0].rsplit(":", 1)
        for i in range(5):
            tx.sendto(pkt("attitude", 1.0 + i), (host, int(port)))
        deadline = time.monotonic() + 20
        while link.received < 5 and time.monotonic() < deadline:
            time.sleep(0.02)
        summary = link.telemetry_summary()
        assert summary["authenticated"] is False and summary["recorded"] == 5 and summary["refused"] == {}
    finally:
        tx.close()
        link.close()
