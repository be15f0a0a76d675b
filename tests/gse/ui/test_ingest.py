"""A backlog on the real downlink is decoded in bounded batches, one per event-loop turn, with the
loop's timers served in between, and every packet is counted: nothing is dropped to catch up."""

import socket
import time

import pytest
from PySide6 import QtCore

from estimator.protocols.telemetry.examples import pkt
from gse.link.downlink import Downlink
from gse.ui.window import INGEST_PER_TURN

BACKLOG = 12 * INGEST_PER_TURN + 37          # not a multiple of the batch: the last one is short


@pytest.fixture
def live(open_window):
    return open_window(size=(1000, 700), downlink=Downlink("127.0.0.1:0"), stale_after_s=1e6, redraw_hz=1)


def queue_backlog(window, datagrams):
    """Send the datagrams and wait, without running the event loop, until the reader thread holds all."""
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for d in datagrams:
            tx.sendto(d, window.downlink.address)
    finally:
        tx.close()
    deadline = time.monotonic() + 10.0
    while window.downlink.pending() < len(datagrams) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert window.downlink.pending() == len(datagrams)


def test_a_backlog_is_drained_over_several_loop_turns_and_every_packet_is_counted(live, qtbot):
    raises = list(range(0, BACKLOG, 50))     # alarm events: raised and cleared in turn

    def event(i):
        level = 1 - raises.index(i) % 2
        return pkt("alarm_event", 100.0 + 0.001 * i, seq=i, alarm_id=i, level=level, previous_level=1 - level,
                   value=0.31 if level else 0.2, threshold=0.3 if level else 0.25)

    datagrams = [event(i) if i in raises else pkt("attitude", 100.0 + 0.001 * i, seq=i, y_m=0.001 * i)
                 for i in range(BACKLOG)]
    seen = []                                # packets counted whenever a zero-time timer gets a turn
    ticker = QtCore.QTimer()
    ticker.timeout.connect(lambda: seen.append(live.ground.counters.total_received))
    queue_backlog(live, datagrams)
    turns0 = live.ingest_turns
    ticker.start(0)
    qtbot.waitUntil(lambda: live.ground.counters.total_received == BACKLOG, timeout=10_000)
    ticker.stop()
    assert live.ground.counters.received["attitude"] == BACKLOG - len(raises)
    assert live.ground.counters.received["alarm_event"] == len(raises)
    assert live.ground.counters.total_rejected == 0 and live.downlink.overflowed == 0
    assert [aid for aid, _ in live.alarm_shown] == raises           # each event painted, in order
    assert live.ingest_turns - turns0 >= -(-BACKLOG // INGEST_PER_TURN)
    partial = sorted({n for n in seen if 0 < n < BACKLOG})
    assert len(partial) >= BACKLOG // INGEST_PER_TURN // 2, f"the loop was not served in between: {partial}"
    assert live.ground.store.latest_t_s() == pytest.approx(100.0 + 0.001 * (BACKLOG - 1), abs=1e-6)


def test_a_redraw_decodes_what_waits_but_leaves_the_rest_of_a_backlog_for_the_loop(live):
    n = 8 * INGEST_PER_TURN
    queue_backlog(live, [pkt("attitude", 10.0 + 0.01 * i, seq=i) for i in range(n)])
    live.timer.stop()
    live.redraw()                             # polls before and between its stages: whole batches each
    got = live.ground.counters.total_received
    assert INGEST_PER_TURN <= got < n and got % INGEST_PER_TURN == 0
    assert live.downlink.pending() == n - got
