"""A sender that is no onboard program: garbage datagrams from a plain UDP socket to the real window.

Each bad datagram is counted once as rejected, by kind and reason, on the Link tab (never counted as
received, never shown); packets lost from a kind's sequence count show there too; and the good packets
around them are shown.
"""

import math
import random
import socket
import time

import pytest

from estimator.protocols.telemetry import encode_command
from estimator.protocols.telemetry.examples import pkt
from gse.link.downlink import Downlink


@pytest.fixture
def live(open_window):
    return open_window(size=(1000, 700), downlink=Downlink("127.0.0.1:0"), stale_after_s=1e6)


def link_rows(window):
    t = window.link.counts
    return {t.item(r, 0).text(): tuple(int(t.item(r, c).text()) for c in (1, 2, 3))
            for r in range(t.rowCount())}


def test_garbage_is_counted_once_by_reason_and_the_good_packets_are_shown(live, qtbot):
    rng = random.Random(7)
    bad = [b"", b"\x00", bytes(rng.randrange(256) for _ in range(100)),
           bytes(rng.randrange(256) for _ in range(60_000)),
           pkt("estimator_state", 5.0, seq=0, slip=0.2) + b"xyz",            # a good packet, a bad tail
           encode_command("stop_wheels", 1, bytes(32), {}),                   # a command, not telemetry
           pkt("alarm_event", 5.1, alarm_id=1, level=9, value=0.95, threshold=0.9),
           pkt("estimator_state", 5.2, seq=1, slip=0.95, alarm_level=7),
           pkt("reconstruction_tile", 5.3, cell_m=math.nan)]
    good = [pkt("attitude", 5.0 + 0.05 * seq, seq=seq) for seq in (0, 1, 5)]   # 2, 3 and 4 never sent
    good.append(pkt("estimator_state", 5.4, seq=2, slip=0.25, alarm_level=0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for datagram in bad + good:
            tx.sendto(datagram, live.downlink.address)
    finally:
        tx.close()
    c = live.ground.counters
    qtbot.waitUntil(lambda: c.total_received + c.total_rejected == len(bad) + len(good) + 1, timeout=10_000)
    live.redraw()
    assert c.received == {"estimator_state": 2, "attitude": 3}
    assert c.total_rejected == len(bad) and c.rejected["unreadable"] == 3         # empty, 1 byte, the tail
    assert c.reasons["bad_level"] == 2 and c.reasons["bad_tile"] == 1 and c.rejected["stop_wheels"] == 1
    rows = link_rows(live)
    assert rows["attitude"] == (3, 0, 3) and rows["alarm_event"] == (0, 1, 0)
    assert rows["estimator_state"] == (2, 1, 0) and rows["reconstruction_tile"] == (0, 1, 0)
    assert "bad_level 2" in live.link.reasons.text() and "empty datagram" not in live.link.reasons.text()
    assert live.ground.alarms.shown() == [] and live.ground.level_name() == "none"
    assert live.ground.store.rover["state"].column("slip")[-1] == pytest.approx(0.25)
    assert f"{len(bad)} rejected" in live.status.text()


def test_datagrams_the_tool_drops_when_it_falls_behind_are_counted_and_shown(open_window, qtbot):
    w = open_window(downlink=Downlink("127.0.0.1:0", max_queued=10), stale_after_s=1e6)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for seq in range(50):                # sent while the window runs no event loop: it falls behind
            tx.sendto(pkt("attitude", 1.0 + 0.05 * seq, seq=seq), w.downlink.address)
    finally:
        tx.close()
    deadline = time.monotonic() + 10
    while w.downlink.overflowed + w.downlink.pending() < 50 and time.monotonic() < deadline:
        time.sleep(0.01)
    qtbot.waitUntil(lambda: w.ground.counters.total_received == 10, timeout=10_000)
    w.redraw()
    assert w.ground.counters.dropped == 40 and w.ground.counters.to_dict()["dropped_by_tool"] == 40
    assert "40 DROPPED (the tool fell behind)" in w.status.text()
    assert "dropped unread by this tool, which fell behind: 40 datagrams" in w.link.reasons.text()

