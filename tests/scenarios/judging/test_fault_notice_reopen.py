"""Fault metrics' two judge rules: the slots lost across a reopening of the LRF's port are not counted as
emitted against the bench, and a fault kind the onboard saw before a fault began notices it by its last
time when that falls at or after the begin."""

from __future__ import annotations

import math

import pytest

from scenarios.judging.fault_metrics import BenchFaults, fault_metrics, seen_at_or_after

REPORT = [{"target": "lrf", "kind": "tcp_reset", "start_s": 6.0, "index": 0, "begin_s": 16.0,
           "end_s": None, "effects": {"connections_reset": 1}}]
ACCOUNTING = {"emitted": 310, "used": 280, "rejected": {"outside_sweeps": 20}, "lost": 10,
              "lost_across_reopen": 8}


def test_emitted_mismatch_leaves_out_the_slots_lost_across_a_reopening():
    got = fault_metrics({"line_accounting": ACCOUNTING}, {}, None,
                        BenchFaults(REPORT, lines_emitted=302)).metrics
    assert got["emitted_mismatch"] == 0 and got["onboard_lost_across_reopen"] == 8
    plain = {**ACCOUNTING}
    del plain["lost_across_reopen"]
    got = fault_metrics({"line_accounting": plain}, {}, None, BenchFaults(REPORT, lines_emitted=302)).metrics
    assert got["emitted_mismatch"] == 8 and got["onboard_lost_across_reopen"] == 0


def test_seen_at_or_after_takes_the_first_time_then_the_last():
    assert seen_at_or_after({"t_onboard_s": 12.0, "last_onboard_s": 15.0}, 11.0) == 12.0
    assert seen_at_or_after({"t_onboard_s": 3.0, "last_onboard_s": 15.0}, 11.0) == 15.0
    assert seen_at_or_after({"t_onboard_s": 3.0, "last_onboard_s": 5.0}, 11.0) is None
    assert seen_at_or_after({"t_onboard_s": 3.0}, 11.0) is None


def test_a_kind_seen_before_the_fault_notices_it_by_its_last_time():
    summary = {"line_accounting": ACCOUNTING, "started_monotonic_s": 1000.0,
               "faults": [{"kind": "lines_lost", "device": "lrf", "t_onboard_s": 4.0, "last_onboard_s": 17.5,
                           "count": 3},
                          {"kind": "port_lost", "device": "lrf", "t_onboard_s": 16.4, "count": 1}]}
    bench = BenchFaults(REPORT, begin_monotonic_s={0: 1016.0})
    got = fault_metrics(summary, {}, None, bench).metrics
    assert got["fault_notice_s"] == pytest.approx(0.4) and got["faults_noticed"] == 2
    early = {**summary, "faults": [summary["faults"][0] | {"last_onboard_s": 6.0}]}
    got = fault_metrics(early, {}, None, bench).metrics
    assert math.isinf(got["fault_notice_s"]) and got["faults_noticed"] == 0


def test_the_fault_effects_sum_every_effect_of_the_log():
    report = [REPORT[0], {**REPORT[0], "index": 1, "effects": {"scans_dropped": 3, "frames_dropped": 2}}]
    assert fault_metrics({}, {}, None, BenchFaults(report)).metrics["bench_fault_effects"] == 6
    assert fault_metrics({}, {}, None, BenchFaults([])).metrics["bench_fault_effects"] == 0
