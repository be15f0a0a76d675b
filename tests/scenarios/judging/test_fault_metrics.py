"""Fault metrics on a hand-made onboard summary and bench fault log: lines accounted, emitted counts,
the onboard's notice, recovery, lines used during a fault, alarms from bad data; a missing part makes a
metric unavailable with its reason, and a criterion on it fails as "not available"."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from scenarios.format.criteria import Criterion
from scenarios.format.metrics import METRICS
from scenarios.judging.fault_metrics import BenchFaults, fault_metrics, names_fault, windows

ACCOUNTING = {"emitted": 300, "used": 250, "rejected": {"duplicate": 5, "outside_sweeps": 30}, "lost": 15}
REPORT = [
    {"target": "lrf", "kind": "bitflip", "rate": 0.1, "start_s": 5.0, "duration_s": 2.0, "index": 0,
     "begin_s": 15.0, "end_s": 17.0, "effects": {"scans_bitflipped": 4}},
    {"target": "lrf", "kind": "drop", "rate": 0.05, "start_s": 1.0, "duration_s": 1.0, "index": 1,
     "begin_s": 11.0, "end_s": 12.0, "effects": {"scans_dropped": 1}},
]


def line(t_s: float, attitude_changed: bool = False) -> SimpleNamespace:
    """A used line as the metrics read it."""
    return SimpleNamespace(t_s=t_s, attitude_changed=attitude_changed)


def record(t_s: float, level: int = 0, rejected: bool = False) -> SimpleNamespace:
    """A travel record with an alarm change of ``level`` (0: none)."""
    alarms = (SimpleNamespace(level=level),) if level else ()
    return SimpleNamespace(t_s=t_s, alarms=alarms, slip=SimpleNamespace(rejected=rejected))


LINES = {"reference": [line(t) for t in (5.0, 5.05)],
         "moving": [line(10.0), line(11.5), line(16.0), line(17.3), line(18.0, attitude_changed=True)]}
RECORDS = [record(10.0, 1), record(16.0, 2), record(17.3, 1, rejected=True), record(18.0, 3),
           record(19.0, 1)]


def summary(**extra: object) -> dict:
    """An onboard summary with the given keys over a plain one."""
    return {"stopped_by": "plan", "line_accounting": ACCOUNTING,
            "faults": [{"kind": "lrf_checksum", "device": "lrf", "t_onboard_s": 20.2},
                       {"kind": "lines_lost", "device": "lrf", "t_onboard_s": 16.5}], **extra}


def test_line_accounting_and_the_emitted_counts():
    got = fault_metrics(summary(), LINES, RECORDS, BenchFaults(REPORT, lines_emitted=298)).metrics
    assert got["lines_accounted"] == 1 and got["lines_unaccounted"] == 0
    counts = (got["onboard_lines_emitted"], got["onboard_lines_used"], got["onboard_lines_rejected"])
    assert counts == (300, 250, 35)
    assert got["bench_lines_emitted"] == 298 and got["emitted_mismatch"] == 2
    off = fault_metrics(summary(line_accounting={**ACCOUNTING, "lost": 14}), LINES, RECORDS,
                        BenchFaults(REPORT))
    assert off.metrics["lines_accounted"] == 0 and off.metrics["lines_unaccounted"] == 1
    assert "bench_lines_emitted" not in off.metrics and "emitted_mismatch" in off.unavailable


def test_without_line_accounting_its_metrics_are_unavailable_with_the_reason():
    got = fault_metrics({"faults": []}, LINES, RECORDS, BenchFaults(REPORT))
    assert "lines_accounted" not in got.metrics
    assert "line_accounting" in got.unavailable["lines_accounted"]
    verdict = Criterion(metric="lines_accounted", op="==", value=1).evaluate(
        {**got.metrics, "metrics_unavailable": got.unavailable})
    assert not verdict.passed and "not available" in verdict.note and "line_accounting" in verdict.note


def test_notice_on_the_onboard_clock_when_its_start_is_given():
    bench = BenchFaults(REPORT, begin_monotonic_s={1: 1011.0, 0: 1015.0})
    got = fault_metrics(summary(started_monotonic_s=1000.0), LINES, RECORDS, bench).metrics
    # the first fault (drop) began at host 1011.0 = onboard 11.0; the first fault seen after: 16.5
    assert got["fault_notice_s"] == pytest.approx(5.5) and got["fault_notice_clock"] == "onboard"
    assert got["faults_noticed"] == 2 and got["faults_scheduled"] == 2


def test_notice_is_unavailable_without_the_onboard_clock_start():
    bench = BenchFaults(REPORT, begin_monotonic_s={1: 1011.0})
    ended = summary(stopped_by="device", stopped_in={"phase": "moving", "t_s": 14.0})
    assert "fault_notice_s" not in fault_metrics(ended, LINES, RECORDS, bench).metrics
    plain = fault_metrics(summary(), LINES, RECORDS, bench)
    assert "fault_notice_s" not in plain.metrics
    assert "started_monotonic_s" in plain.unavailable["fault_notice_s"]
    assert "no scheduled fault began" in fault_metrics(summary(), LINES, RECORDS,
                                                       BenchFaults(REPORT)).unavailable["fault_notice_s"]


def test_recovery_lines_during_faults_and_alarms_from_bad_data():
    got = fault_metrics(summary(), LINES, RECORDS, BenchFaults(REPORT)).metrics
    assert got["fault_recover_s"] == pytest.approx(0.3)  # 17.3 is the first line used after 17.0
    assert got["lines_used_during_fault"] == 2  # 11.5 (drop window) and 16.0 (bitflip window)
    # 16.0: inside the bitflip window; 17.3: slip rejected; 18.0: attitude changed. 10.0 and 19.0 are clean.
    assert got["alarms_from_flagged_lines"] == 3
    never = fault_metrics(summary(), {"moving": [line(10.0)]}, None, BenchFaults(REPORT))
    assert math.isinf(never.metrics["fault_recover_s"])
    assert "alarms_from_flagged_lines" in never.unavailable


def test_a_drop_window_is_not_bad_data_a_reboot_window_lasts_a_second():
    reboot = {"target": "lrf", "kind": "reboot", "start_s": 2.0, "index": 2, "begin_s": 12.0, "end_s": 12.0,
              "effects": {}}
    assert windows([*REPORT, reboot], {"lrf": ("reboot", "bitflip")}) == [(15.0, 17.0), (12.0, 13.0)]
    assert windows([reboot], reboot_s=0.0) == [(12.0, 12.0)]


def test_every_fault_metric_is_declared():
    names = set(fault_metrics(summary(started_monotonic_s=1.0), LINES, RECORDS,
                              BenchFaults(REPORT, {1: 2.0}, 300)).metrics)
    assert names <= set(METRICS)


def test_the_failure_names_the_fault_by_its_first_cause():
    reboot = {"target": "lrf", "kind": "reboot", "begin_s": 12.0, "index": 0}
    assert names_fault("lrf: device reboot: its clock stepped back from 27.1 s to 0.2 s", reboot)
    assert not names_fault("can: port lost at onboard t=3.000 s (no data since); then lrf reboot", reboot)
    silent = {"target": "amu", "kind": "silent", "begin_s": 12.0, "index": 0}
    assert names_fault("amu: no frame for 3.0 s (silent)", silent)
    got = fault_metrics(summary(stopped_by="device", device_failure="lrf reboot", stopped_in={"t_s": 13.0}),
                        LINES, RECORDS, BenchFaults([reboot], {0: 5.0}))
    assert got.metrics["failure_names_fault"] == 1
    assert "named no device failure" in fault_metrics(summary(), LINES, RECORDS, BenchFaults(
        [reboot], {0: 5.0})).unavailable["failure_names_fault"]
