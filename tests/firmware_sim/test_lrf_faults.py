"""Scheduled LRF faults at the wire (manual clock, no ports): each kind at its time, counted as seen.

A twin sensor without faults, on the same scripted LRF, gives the bytes each scan would have had.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from estimator.drivers.scip_framing import split_block
from estimator.errors import ProtocolError
from estimator.protocols.samples import LRF_NO_ECHO_MM
from estimator.protocols.scip import ScanReply, ScipChecksumError, ScipReply, encode_status
from firmware_sim.backends import ConstantAmu, ManualClock, ScriptedLrf
from firmware_sim.devices import Backends, DeviceSet, DeviceSetConfig
from firmware_sim.fault_plan import FaultEvent, FaultPlan
from firmware_sim.scip.wire_faults import data_positions
from tests.firmware_sim.lrf_fault_rig import decoded, make_rig, stamp_of, streamed

WINDOW = (1.02, 10.0)
"""start_s, duration_s of the rate faults: scans 21..220 (200 scans), away from any 50 ms boundary."""
RUN_S = 12.0
ECHO = b"MD0000076000000"
"""The echo of every scan of an unlimited MD of all steps (remaining count 00)."""


def in_window(stamp_ms: int, start_s: float, duration_s: float) -> bool:
    return start_s <= stamp_ms / 1000.0 < start_s + duration_s


def binomial_ok(k: int, n: int, p: float, sigmas: float = 4.0) -> bool:
    return abs(k - n * p) <= sigmas * math.sqrt(n * p * (1 - p))


def rate_run(kind: str, rate: float = 0.3, seed: int = 7):
    rig = make_rig([FaultEvent(target="lrf", kind=kind, start_s=WINDOW[0], duration_s=WINDOW[1], rate=rate)],
                   seed=seed)
    return rig, streamed(rig, RUN_S)


@pytest.fixture(scope="module")
def truth() -> list[bytes]:
    """The scans of the stream without faults, one write each."""
    return streamed(make_rig(), RUN_S)


def scan_slots(truth: list[bytes]) -> int:
    return sum(in_window(stamp_of(c), *WINDOW) for c in truth)


def test_no_fault_no_change(truth):
    rig = make_rig([FaultEvent(target="can", kind="drop", rate=1.0)])
    assert streamed(rig, RUN_S) == truth
    assert rig.sensor.scans_emitted == len(truth) == rig.session.scans_emitted
    assert [stamp_of(c) for c in truth] == [50 * k for k in range(len(truth))]


def test_drop_loses_whole_scans_in_the_window_only(truth):
    rig, got = rate_run("drop")
    kept = iter(got)
    lost = []
    nxt = next(kept)
    for chunk in truth:
        if chunk == nxt:
            nxt = next(kept, None)
        else:
            lost.append(stamp_of(chunk))
    assert nxt is None
    assert all(in_window(s, *WINDOW) for s in lost)
    assert rig.effects() == {"scans_dropped": len(lost)}
    assert binomial_ok(len(lost), scan_slots(truth), 0.3)
    assert rig.sensor.scans_emitted == len(truth)  # a dropped scan was sent: the wire lost it


def test_duplicate_sends_the_same_bytes_twice(truth):
    rig, got = rate_run("duplicate")
    twice = [stamp_of(a) for a, b in itertools.pairwise(got) if a == b]
    assert [c for i, c in enumerate(got) if i == 0 or c != got[i - 1]] == truth
    assert all(in_window(s, *WINDOW) for s in twice)
    assert rig.effects() == {"scans_duplicated": len(twice)}
    assert binomial_ok(len(twice), scan_slots(truth), 0.3)
    assert rig.sensor.scans_emitted == len(got) == len(truth) + len(twice)


def test_truncate_cuts_inside_the_data(truth):
    rig, got = rate_run("truncate")
    assert len(got) == len(truth)
    cut = [(g, t) for g, t in zip(got, truth, strict=True) if g != t]
    for g, t in cut:
        assert t.startswith(g) and in_window(stamp_of(t), *WINDOW)
        assert len(g) - 1 in data_positions(t)  # its last byte is a payload character of a data line
        with pytest.raises(AssertionError):
            decoded(g)  # no closing LF LF
    assert rig.effects() == {"scans_truncated": len(cut)}
    assert binomial_ok(len(cut), scan_slots(truth), 0.3)
    assert rig.sensor.scans_emitted == len(truth)
    # the host's view: the byte stream cut at LF LF, each block split at the stream's echo (the driver's way)
    pieces = [p for block in b"".join(got).split(b"\n\n") if block for p in split_block(block, ECHO)[1]]
    bad = 0
    for piece in pieces:
        try:
            reply = decoded(piece + b"\n\n")
        except ProtocolError:
            bad += 1
        else:
            assert isinstance(reply, ScanReply)
    assert (bad, len(pieces)) == (len(cut), len(truth))


def test_bitflip_flips_one_data_bit_and_the_checksum_fails(truth):
    rig, got = rate_run("bitflip")
    assert len(got) == len(truth)
    flipped = 0
    for g, t in zip(got, truth, strict=True):
        if g == t:
            continue
        flipped += 1
        assert in_window(stamp_of(t), *WINDOW) and len(g) == len(t)
        (i,) = [j for j in range(len(g)) if g[j] != t[j]]
        assert i in data_positions(t) and bin(g[i] ^ t[i]).count("1") == 1 and 0x30 <= g[i] <= 0x6F
        with pytest.raises(ScipChecksumError):
            decoded(g)
    assert rig.effects() == {"scans_bitflipped": flipped}
    assert binomial_ok(flipped, scan_slots(truth), 0.3)


def test_unstable_answers_0m_for_the_scan(truth):
    rig, got = rate_run("unstable")
    assert len(got) == len(truth)
    unstable = [(g, t) for g, t in zip(got, truth, strict=True) if g != t]
    for g, t in unstable:
        assert in_window(stamp_of(t), *WINDOW)
        assert g == ECHO + b"\n" + encode_status("0M") + b"\n\n"
        reply = decoded(g)
        assert isinstance(reply, ScipReply) and reply.status == "0M"
    assert rig.effects() == {"scans_unstable": len(unstable)}
    assert binomial_ok(len(unstable), scan_slots(truth), 0.3)
    assert rig.sensor.scans_emitted == len(truth)


def test_unstable_in_a_counted_stream_keeps_the_remaining_count():
    rig = make_rig([FaultEvent(target="lrf", kind="unstable", start_s=0.12, duration_s=0.05, rate=1.0)])
    got = streamed(rig, 1.0, b"MD0000076000004\n")
    assert [c.split(b"\n")[:2] for c in got] == [[b"MD0000076000003", b"99b"], [b"MD0000076000002", b"99b"],
                                                [b"MD0000076000001", b"99b"], [b"MD0000076000000", b"0Mm"]]
    assert not rig.sensor.laser_on  # the MD lit it and darkens it after its last scan, 0M or not


@pytest.mark.parametrize("kind", ["drop", "duplicate", "truncate", "bitflip", "unstable"])
def test_rate_draws_come_from_the_seed(kind):
    _, a = rate_run(kind, seed=7)
    _, b = rate_run(kind, seed=7)
    _, c = rate_run(kind, seed=8)
    assert a == b and a != c


def test_silent_sends_nothing_and_hears_nothing_while_the_counter_runs():
    start, duration = 1.02, 0.5
    rig = make_rig([FaultEvent(target="lrf", kind="silent", start_s=start, duration_s=duration)])
    rig.send(b"MD0000076000000\n")
    rig.run_until(1.2)
    rig.send(b"VV\n")  # not heard
    rig.run_until(1.6)
    mark = len(rig.writes)
    rig.send(b"VV\n")
    assert rig.writes[mark][1].startswith(b"VV\n00P\n")
    rig.run_until(3.0)
    assert not [t for t, _ in rig.writes if start <= t < start + duration]
    stamps = [stamp_of(d) for _, d in rig.writes[1:] if d.startswith(b"MD")]
    silenced = [50 * k for k in range(20, 30)]  # complete (sent) at 1.05 .. 1.50
    assert stamps == [50 * k for k in range(len(stamps) + len(silenced)) if 50 * k not in silenced]
    assert rig.effects() == {"scans_silenced": 10}
    assert rig.sensor.scans_emitted == len(stamps)


def test_reboot_restarts_the_counter_ends_the_stream_and_boots_for_boot_s():
    at = 2.02
    rig = make_rig([FaultEvent(target="lrf", kind="reboot", start_s=at)])
    calls: list[tuple[float, float]] = []
    rig.sensor.on_reboot.append(lambda reboot_s, ready_s: calls.append((reboot_s, ready_s)))
    for command in (b"SS057600\n", b"HS1\n"):
        rig.send(command)
    assert (rig.sensor.bitrate, rig.sensor.high_sensitivity) == (57600, 1)
    rig.send(b"MD0000076000000\n")
    rig.run_until(3.0)
    assert calls == [(at, at + 1.5)]
    assert rig.effects() == {"reboots": 1} and rig.sensor.reboots == 1
    scans = [(t, d) for t, d in rig.writes if d.startswith(b"MD") and b"\n99b\n" in d]
    assert [stamp_of(d) for _, d in scans] == [50 * k for k in range(40)]  # the last one sent at 2.00
    assert max(t for t, _ in rig.writes) < at
    assert rig.sensor.scans_emitted == 40
    s = rig.sensor
    assert (s.laser_on, s.bitrate, s.high_sensitivity, rig.session.stream) == (False, 115200, 0, None)
    rig.send(b"II\n")  # still booting
    rig.run_until(3.6)
    assert max(t for t, _ in rig.writes) < at
    rig.send(b"II\n")
    items = decoded(rig.writes[-1][1])
    assert isinstance(items, ScipReply)
    assert items.items()["LASR"] == "OFF" and int(items.items()["TIME"], 16) == 1580
    rig.send(b"BM\nGD0000076001\n")
    rig.run_until(3.7)
    gd = decoded(rig.writes[-1][1])
    assert isinstance(gd, ScanReply) and gd.timestamp_ms == 3600 - 2020  # counted from the power cycle
    rig.run_until(5.0)
    assert calls == [(at, at + 1.5)]  # once


def test_reboot_boot_time_is_the_configs():
    rig = make_rig([FaultEvent(target="lrf", kind="reboot", start_s=0.5)], boot_s=0.2)
    rig.run_until(0.65)
    rig.send(b"VV\n")
    assert not rig.writes
    rig.run_until(0.75)
    rig.send(b"VV\n")
    assert len(rig.writes) == 1


def ranges_by_stamp(chunks: list[bytes]) -> dict[int, np.ndarray]:
    out = {}
    for chunk in chunks:
        reply = decoded(chunk)
        assert isinstance(reply, ScanReply)
        out[reply.timestamp_ms] = reply.ranges
    return out


MEASURE_WINDOW = (1.02, 1.0)
"""Scans 21..40 (t_s 1.05 .. 2.00)."""


Ranges = dict[int, np.ndarray]


def measure_run(event: FaultEvent, seed: int = 0) -> tuple[Ranges, Ranges, dict[str, int]]:
    rig = make_rig([event], seed=seed)
    got = ranges_by_stamp(streamed(rig, 3.0))
    truth = ranges_by_stamp(streamed(make_rig(), 3.0))
    assert list(got) == list(truth)  # every scan, its timestamp as always
    return got, truth, rig.effects()


def test_stuck_mirror_repeats_the_first_scan_of_its_window():
    got, truth, effects = measure_run(FaultEvent(target="lrf", kind="stuck_mirror", start_s=MEASURE_WINDOW[0],
                                                 duration_s=MEASURE_WINDOW[1]))
    for stamp, ranges in got.items():
        expected = truth[1050] if in_window(stamp, *MEASURE_WINDOW) else truth[stamp]
        assert np.array_equal(ranges, expected), stamp
    assert effects == {"scans_repeated": 19}


@pytest.mark.parametrize("bias", [250.0, -2000.0])
def test_range_bias_moves_every_valid_range_and_keeps_error_codes(bias):
    got, truth, effects = measure_run(FaultEvent(target="lrf", kind="range_bias", start_s=MEASURE_WINDOW[0],
                                                 duration_s=MEASURE_WINDOW[1], bias_mm=bias))
    for stamp, ranges in got.items():
        t = truth[stamp]
        if in_window(stamp, *MEASURE_WINDOW):
            assert (t == LRF_NO_ECHO_MM).sum() > 0
            expected = np.where(t >= 100, np.maximum(t + int(bias), 100), t)
        else:
            expected = t
        assert np.array_equal(ranges, expected), stamp
    assert effects == {"scans_biased": 20}


def test_no_echo_at_its_rate_per_step():
    rate = 0.2
    event = FaultEvent(target="lrf", kind="no_echo", start_s=MEASURE_WINDOW[0], duration_s=MEASURE_WINDOW[1],
                       rate=rate)
    got, truth, effects = measure_run(event)
    hits = valid = 0
    for stamp, ranges in got.items():
        t = truth[stamp]
        changed = ranges != t
        if not in_window(stamp, *MEASURE_WINDOW):
            assert not changed.any()
            continue
        assert (ranges[changed] == LRF_NO_ECHO_MM).all()
        hits += int(changed.sum())
        valid += int((t != LRF_NO_ECHO_MM).sum())
    assert effects == {"scans_no_echo": 20, "steps_no_echo": hits}
    assert binomial_ok(hits, valid, rate)
    again, _, _ = measure_run(event)
    other, _, _ = measure_run(event, seed=1)
    assert all(np.array_equal(again[s], got[s]) for s in got)
    assert any(not np.array_equal(other[s], got[s]) for s in got)


def test_a_gd_sees_the_same_faulty_measurement_as_the_stream():
    rig = make_rig([FaultEvent(target="lrf", kind="no_echo", start_s=1.02, duration_s=1.0, rate=0.3)])
    other: list[bytes] = []
    poller = rig.sensor.connect(other.append)
    got = streamed(rig, 1.53)
    poller.feed(b"GD0000076001\n")
    gd = decoded(other[-1])
    assert isinstance(gd, ScanReply) and gd.timestamp_ms == 1450
    assert np.array_equal(gd.ranges, ranges_by_stamp(got)[1450])


def test_device_set_hands_its_plan_to_the_sensor(tmp_path):
    clock = ManualClock(0.0)
    plan = FaultPlan([FaultEvent(target="lrf", kind="silent", start_s=0.1, duration_s=0.2)])
    backends = Backends(ScriptedLrf(clock), ConstantAmu(clock))
    dev = DeviceSet(tmp_path, backends, DeviceSetConfig(lrf_tcp_port=0), fault_plan=plan)
    assert dev.lrf.fault_plan is plan
    plan.arm(0.0)
    assert dev.lrf.quiet(0.2) and not dev.lrf.quiet(0.35)


def test_each_stream_keeps_its_count_and_its_end():
    rig = make_rig([FaultEvent(target="lrf", kind="reboot", start_s=1.02)])
    streamed(rig, 0.5, b"MD0000076000003\n")  # 3 scans, then it ends by itself
    rig.send(b"MD0000076000000\n")
    rig.run_until(0.8)
    rig.send(b"QT\nMD0000076000000\n")
    rig.run_until(2.0)
    streams = rig.sensor.streams
    # from the scan measured after the MD arrived; the third ends at the reboot, its last scan sent at 1.00
    assert [s.emitted for s in streams] == [3, 5, 3]
    assert [s.after_s for s in streams] == pytest.approx([0.0, 0.5, 0.8])
    assert [s.ended_s for s in streams] == pytest.approx([0.15, 0.8, 1.02], abs=0.006)
    assert rig.sensor.scans_emitted == 11 == rig.session.scans_emitted
