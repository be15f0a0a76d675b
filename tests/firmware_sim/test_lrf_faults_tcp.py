"""Scheduled LRF faults over a real TCP port, seen by hokuyolx (an independent client) and by our codec.

The sensor is paced at speed 1.0; the plan is armed at the wall-clock moment the client starts, and
each scan's membership in a window is read off the plan (``covers``) with the scan's exact time.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pytest
from hokuyolx import HokuyoLX
from hokuyolx.exceptions import HokuyoChecksumMismatch, HokuyoException

from estimator.protocols.samples import LRF_NO_ECHO_MM
from estimator.protocols.scip import ReplyDeframer, ScanReply
from firmware_sim.backends import ScriptedLrf, ScriptedLrfConfig
from firmware_sim.fault_plan import FaultEvent, FaultPlan
from firmware_sim.ports import TcpServer
from firmware_sim.scip.sensor import ScipSensor
from tests.clocks import WallClock
from tests.devices import served_lrf


@dataclass
class Served:
    clock: WallClock
    lrf: ScriptedLrf
    plan: FaultPlan
    sensor: ScipSensor
    server: TcpServer

    def arm(self) -> float:
        """Arm the plan now; returns the origin."""
        t0 = self.clock()
        self.plan.arm(t0)
        return t0

    def scan_time(self, stamp_ms: int, zero_s: float = 0.0) -> float:
        """The exact time of the backend's scan carrying this timestamp (counter zero at zero_s)."""
        return self.lrf.line_at(stamp_ms / 1000.0 + zero_s).t_s

    def hokuyo(self, timeout_s: float = 3.0) -> HokuyoLX:
        return HokuyoLX(addr=("127.0.0.1", self.server.port), tsync=False, convert_time=False,
                        timeout=timeout_s)


@contextmanager
def served(events: list[FaultEvent], seed: int = 0) -> Iterator[Served]:
    clock = WallClock()
    lrf = ScriptedLrf(clock, ScriptedLrfConfig(noise_mm=7.0, seed=3))
    plan = FaultPlan(events, seed=seed)
    sensor = ScipSensor(lrf, fault_plan=plan)
    with served_lrf(sensor, clock) as (server, _):
        yield Served(clock, lrf, plan, sensor, server)


def test_hokuyolx_sees_unstable_scans_skipped_a_range_bias_and_no_echo_steps():
    events = [FaultEvent(target="lrf", kind="unstable", start_s=1.0, duration_s=1.0, rate=0.5),
              FaultEvent(target="lrf", kind="range_bias", start_s=2.2, duration_s=1.0, bias_mm=300.0),
              FaultEvent(target="lrf", kind="no_echo", start_s=3.4, duration_s=0.5, rate=0.1)]
    with served(events, seed=4) as s:
        laser = s.hokuyo()
        try:
            s.arm()
            got = list(laser.iter_dist(scans=90))
        finally:
            laser.close()
        unstable, bias, no_echo = s.plan.faults
        stamps = [ts for _, ts, _ in got]
        slots = range(stamps[0], stamps[-1] + 1, 50)
        missing = [ts for ts in slots if ts not in stamps]
        assert missing and all(unstable.covers(s.scan_time(ts)) for ts in missing)
        assert unstable.effects == {"scans_unstable": len(missing)}
        assert len(got) + len(missing) == 90 == s.sensor.scans_emitted
        hits = 0
        for ranges, ts, _ in got:
            t_s = s.scan_time(ts)
            truth = s.lrf.line_at(t_s).ranges_mm
            if bias.covers(t_s):
                assert np.array_equal(ranges, np.where(truth >= 100, truth + 300, truth))
            elif no_echo.covers(t_s):
                changed = ranges != truth
                assert (ranges[changed] == LRF_NO_ECHO_MM).all()
                hits += int(changed.sum())
            else:
                assert np.array_equal(ranges, truth), ts
        assert bias.effects["scans_biased"] == 20
        assert hits > 0 and no_echo.effects["steps_no_echo"] == hits


def test_hokuyolx_finds_the_flipped_bit_by_its_checksum():
    events = [FaultEvent(target="lrf", kind="bitflip", start_s=0.5, duration_s=10.0, rate=1.0)]
    with served(events) as s:
        laser = s.hokuyo()
        stamps = []
        try:
            s.arm()
            with pytest.raises(HokuyoChecksumMismatch):
                for _, ts, _ in laser.iter_dist():
                    stamps.append(ts)
        finally:
            laser.close()
        (flip,) = s.plan.faults
        assert stamps and not any(flip.covers(s.scan_time(ts)) for ts in stamps)
        assert flip.effects["scans_bitflipped"] >= 1


def test_hokuyolx_stream_just_stops_at_a_reboot_and_the_counter_restarts():
    events = [FaultEvent(target="lrf", kind="reboot", start_s=1.0)]
    with served(events) as s:
        calls: list[tuple[float, float]] = []
        s.sensor.on_reboot.append(lambda a, b: calls.append((a, b)))
        laser = s.hokuyo(timeout_s=0.6)
        stamps = []
        try:
            t0 = s.arm()
            with pytest.raises(HokuyoException, match="timeout"):
                for _, ts, _ in laser.iter_dist():
                    stamps.append(ts)
            assert stamps and s.scan_time(stamps[-1]) + 0.05 < t0 + 1.0  # the last one sent before the cut
            assert calls == [(t0 + 1.0, t0 + 2.5)]
            while s.clock() < t0 + 2.6:
                time.sleep(0.02)
            laser.activate()
            ts, ranges = laser.get_dist()
            since_ms = (s.clock() - (t0 + 1.0)) * 1000.0
            assert 1500 < ts < since_ms  # counted from the power cycle, not from the first boot
            assert np.array_equal(ranges, s.lrf.line_at(s.scan_time(ts, t0 + 1.0)).ranges_mm)
        finally:
            laser.close()
        assert s.sensor.reboots == 1 and s.plan.faults[0].effects == {"reboots": 1}


def read_stream(sock: socket.socket, deframer: ReplyDeframer, limit_s: float = 10.0) -> list:
    """Replies read until the stream's last scan (remaining count 0) or limit_s."""
    replies: list = []
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        replies += deframer.feed(sock.recv(65536))
        if replies and isinstance(replies[-1], ScanReply) and replies[-1].remaining == 0:
            return replies
    raise AssertionError(f"no last scan within {limit_s} s")


def test_project_codec_over_tcp_counts_what_the_plan_counts():
    events = [FaultEvent(target="lrf", kind="drop", start_s=0.5, duration_s=2.0, rate=0.3),
              FaultEvent(target="lrf", kind="duplicate", start_s=0.5, duration_s=2.0, rate=0.3),
              FaultEvent(target="lrf", kind="bitflip", start_s=2.5, duration_s=1.0, rate=0.3)]
    with served(events, seed=2) as s, socket.create_connection(("127.0.0.1", s.server.port), 3) as sock:
        s.arm()
        sock.sendall(b"MD0000076000080\n")
        deframer = ReplyDeframer()
        replies = read_stream(sock, deframer)
        drop, dup, flip = s.plan.faults
        scans = [r for r in replies if isinstance(r, ScanReply)]
        stamps = [r.timestamp_ms for r in scans]
        assert len(stamps) - len(set(stamps)) == dup.effects["scans_duplicated"] > 0
        assert deframer.stats.bad_checksum == flip.effects["scans_bitflipped"] > 0
        assert len(set(stamps)) + drop.effects["scans_dropped"] + flip.effects["scans_bitflipped"] == 80
        assert s.sensor.scans_emitted == 80 + dup.effects["scans_duplicated"] == len(scans) + \
            drop.effects["scans_dropped"] + deframer.stats.bad_checksum
        slots = range(stamps[0], stamps[-1] + 1, 50)
        for ts in (ts for ts in slots if ts not in stamps):
            t_s = s.scan_time(ts)
            assert drop.covers(t_s) or flip.covers(t_s)
