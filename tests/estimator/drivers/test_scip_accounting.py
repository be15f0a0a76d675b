"""Every scan the SCIP emulator sends is accounted for by the driver and the onboard's LineAccount: received,
rejected on the wire by reason (checksum, truncated, unstable, undecodable), or lost; and the stream is
armed again after the connection drops, its gap counted as lost lines."""

from __future__ import annotations

import time

import pytest

from estimator.drivers.scip_driver import ScipDriver
from estimator.onboard.accounting import LineAccount
from estimator.protocols.samples import LRF_ROTATION_S
from firmware_sim.backends import ScriptedLrf, ScriptedLrfConfig
from firmware_sim.faults import ScipFaults
from firmware_sim.ports import PtyPort, TcpServer
from firmware_sim.scip.sensor import ScipSensor
from firmware_sim.scip.session import ScipSession
from tests.clocks import WallClock
from tests.devices import served_lrf


@pytest.fixture
def sent(monkeypatch) -> list[float]:
    """The device time of every scan the emulator streams (before its faults drop or spoil it)."""
    times: list[float] = []
    original = ScipSession._send_scan

    def counting(self, stream, scan, remaining):
        times.append(round(scan.t_s, 3))
        original(self, stream, scan, remaining)

    monkeypatch.setattr(ScipSession, "_send_scan", counting)
    return times


def _read(driver: ScipDriver, account: LineAccount, until, max_s: float = 20.0) -> list:
    """Poll into the account until ``until(lines)`` or max_s of wall time."""
    lines: list = []
    t_end = time.monotonic() + max_s
    opened = driver.stats.reconnects
    while time.monotonic() < t_end and not until(lines):
        got = driver.poll()
        account.wire(driver.stats.wire_rejects())
        for line in got:
            assert account.add(line.t_s, reopened=driver.stats.reconnects != opened) is None
            opened = driver.stats.reconnects
        lines += got
        time.sleep(0.01)
    return lines


FAULTS = [ScipFaults(drop_scan_prob=0.2, seed=1), ScipFaults(unstable_prob=0.2, seed=2),
          ScipFaults(corrupt_prob=0.3, seed=3),
          ScipFaults(drop_scan_prob=0.1, unstable_prob=0.1, corrupt_prob=0.1, seed=4)]


@pytest.mark.parametrize("faults", FAULTS, ids=["drop", "unstable", "corrupt", "all"])
def test_every_scan_sent_is_received_rejected_or_lost(tmp_path, sent, faults):
    clock = WallClock(0.0)
    sensor = ScipSensor(ScriptedLrf(clock, ScriptedLrfConfig(noise_mm=7.0, seed=3)), faults=faults)
    account = LineAccount()
    with served_lrf(sensor, clock) as (server, _), ScipDriver(server.url) as driver:
        driver.start_stream()
        lines = _read(driver, account, lambda got: len(got) >= 60)
        driver.stop()  # the scans sent before the QT still come, until its reply
        lines += _read(driver, account, lambda got: driver.stream_closed, max_s=5.0)
        assert driver.stream_closed
    first, last = lines[0].t_s, lines[-1].t_s
    in_span = [t for t in sent if first - 1e-6 <= t <= last + 1e-6]
    assert account.received + account.filled + account.lost == len(in_span), (account.wire_rejected,
                                                                                account.lost)
    assert account.emitted == account.received + sum(account.wire_rejected.values()) + account.lost
    state = sensor.faults
    if not faults.drop_scan_prob:  # nothing vanished: every scan streamed is counted, to the stream's end
        assert account.emitted == len(sent), (account.emitted, len(sent), account.wire_rejected)
    if not faults.corrupt_prob:
        assert "bad_status" not in account.wire_rejected, "the ended stream's scans are lines"
    if faults.drop_scan_prob:
        assert account.lost > 0
    if faults.drop_scan_prob and not (faults.unstable_prob or faults.corrupt_prob):
        assert account.wire_rejected == {k: 0 for k in account.wire_rejected} or not account.wire_rejected
        assert account.lost == sum(1 for t in in_span if t not in {round(ln.t_s, 3) for ln in lines})
    if faults.unstable_prob:
        assert account.wire_rejected.get("unstable", 0) > 0 and state.unstable > 0
    if faults.corrupt_prob:
        spoiled = sum(account.wire_rejected.get(k, 0) for k in ("checksum", "undecodable", "bad_status"))
        assert spoiled > 0 and state.corrupted > 0


def test_the_stream_is_armed_again_after_a_tcp_reset_and_its_gap_counted_lost(tmp_path):
    clock = WallClock(0.0)
    sensor = ScipSensor(ScriptedLrf(clock, ScriptedLrfConfig(noise_mm=7.0, seed=3)))
    account = LineAccount()
    second = None
    with served_lrf(sensor, clock) as (server, _):
        driver = ScipDriver(server.url, timeout_s=5.0, backoff_s=(0.02, 0.1))
        try:
            driver.open()
            driver.start_stream()
            before = _read(driver, account, lambda got: len(got) >= 5)
            port = server.port
            server.stop()  # every connection dropped: the sensor ends its stream and darkens
            _read(driver, account, lambda got: driver.stats.port_losses >= 1, max_s=5.0)
            time.sleep(0.5)
            second = TcpServer(sensor.tcp_factory(), port=port).start()
            after = _read(driver, account, lambda got: len(got) >= 5)
        finally:
            driver.close()
            if second is not None:
                second.stop()
    # a new connection is a new session without a stream: lines after it mean BM and MD were sent again
    assert driver.stats.reconnects >= 1
    gap = round((after[0].t_s - before[-1].t_s) / LRF_ROTATION_S) - 1
    assert gap >= 8, "the outage lasted more than half a second"
    assert account.lost == gap and account.emitted == len(before) + len(after) + gap
    assert account.lost_across_reopen == gap, "the gap across the reconnect is counted apart too"


def test_the_stream_is_armed_again_when_its_pty_vanishes_and_returns(tmp_path):
    clock = WallClock(0.0)
    sensor = ScipSensor(ScriptedLrf(clock, ScriptedLrfConfig(noise_mm=7.0, seed=3)))
    account = LineAccount()
    with served_lrf(sensor, clock, tmp_path) as (_, pty):
        assert pty is not None
        driver = ScipDriver(pty.path, timeout_s=5.0, backoff_s=(0.02, 0.1))
        second = None
        try:
            driver.open()
            driver.start_stream()
            before = _read(driver, account, lambda got: len(got) >= 5)
            pty.stop()
            _read(driver, account, lambda got: driver.stats.port_losses >= 1, max_s=5.0)
            time.sleep(0.3)
            second = PtyPort(tmp_path, "lrf", sensor.connect).start()
            assert second.path == pty.path
            after = _read(driver, account, lambda got: len(got) >= 5)
        finally:
            driver.close()
            if second is not None:
                second.stop()
    gap = round((after[0].t_s - before[-1].t_s) / LRF_ROTATION_S) - 1
    assert driver.stats.reconnects >= 1 and gap >= 4
    assert account.lost == gap
