"""Fault metrics of a HIL run: every line accounted for, the onboard's notice of the bench's faults, and no
alarm from bad data; judged from the onboard's summary against the bench's own fault log.

Times: the bench's fault log is on simulated time, which is also the devices' time (the LRF's and the
motor drivers' clocks count simulated time until a reboot restarts them). ``fault_recover_s`` is measured
on that time (the first line used after a fault's end). ``fault_notice_s`` is measured on the onboard's
clock (wall seconds since the app started) when the summary gives that clock's start on the host's
monotonic clock (``started_monotonic_s``): the fault's begin is the host's monotonic time the bench
ticked it, so both ends of the interval are on one clock. Without it the metric is unavailable, with the
reason: the device time the onboard stopped at is no measure of it, as an onboard behind its stream
stops at a device time before the fault's begin (measured: -3.3 s on can_unplug at load 13).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from estimator.mapping.pipeline import LineResult
from estimator.slip.travel import TravelRecord

CORRUPTING = {
    "lrf": ("reboot", "duplicate", "truncate", "bitflip", "unstable", "stuck_mirror", "range_bias",
            "no_echo"),
    "amu": ("reboot", "stuck", "bias", "spike"),
    "can": ("duplicate", "delay"),
}
"""Kinds whose window holds lines or samples that are wrong (not only missing): an alarm on a line in such
a window, or on a line the onboard flagged, is an alarm from bad data. World faults are true events (a
stalled wheel does slip) and are not in this list."""
NAMES = {"reboot": ("reboot",), "silent": ("silent", "silence"), "unplug": ("port lost",),
         "tcp_reset": ("port lost",), "pty_reopen": ("port lost",)}
"""Words by which the onboard's failure names a fault kind (other kinds: the kind, '_' read as a space)."""
DEVICE_NAMES = {"lrf": ("lrf",), "can": ("can",), "amu": ("amu",), "tilt": ("tilt", "motor"),
                "wheels": ("wheel", "motor")}
CORRUPT_REASONS = ("checksum", "truncated", "unstable", "bad_status", "undecodable", "duplicate")
"""Reasons the onboard rejects a reply or line the wire spoiled (the driver's wire rejects, a duplicate)."""
CORRUPT_EFFECTS = ("scans_bitflipped", "scans_truncated", "scans_unstable", "scans_duplicated")
"""What the bench's faults did that the onboard should reject, one reply each."""
REBOOT_WINDOW_S = 1.0
"""A reboot is an instant of the log; the lines of the next second count as inside its window (the
onboard's reboot watch looks for a clock stepping back by more than 1 s)."""


@dataclass
class BenchFaults:
    """What the bench knows of a run's faults: its log, when it ticked each edge, and the scans it emitted."""

    report: list[dict[str, Any]] = field(default_factory=list)
    """FaultPlan.report(): each fault as scheduled (begin_s, end_s on simulated time) and its effects."""
    begin_monotonic_s: dict[int, float] = field(default_factory=dict)
    """Host monotonic time at which the bench ticked each fault's begin, by fault index."""
    lines_emitted: int | None = None
    lines_emitted_source: str = ""


@dataclass
class FaultJudged:
    """Fault metrics and, for each one the run could not give, why."""

    metrics: dict[str, Any]
    unavailable: dict[str, str]


def windows(report: Iterable[Mapping[str, Any]], kinds: Mapping[str, Sequence[str]] | None = None,
            reboot_s: float = REBOOT_WINDOW_S) -> list[tuple[float, float]]:
    """[begin, end] of each fault in the log (of the given kinds by target); a reboot's lasts reboot_s."""
    out = []
    for fault in report:
        if kinds is not None and fault["kind"] not in kinds.get(fault["target"], ()):
            continue
        begin = float(fault["begin_s"])
        end = math.inf if fault.get("end_s") is None else float(fault["end_s"])
        if fault["kind"] == "reboot":
            end = max(end, begin + reboot_s)
        out.append((begin, end))
    return out


def _inside(t_s: float, spans: Sequence[tuple[float, float]]) -> bool:
    return any(lo <= t_s <= hi for lo, hi in spans)


def accounting_metrics(summary: Mapping[str, Any], bench: BenchFaults) -> FaultJudged:
    """lines_accounted / lines_unaccounted, the onboard's emitted, used, rejected and the bench's emitted."""
    out: dict[str, Any] = {}
    why: dict[str, str] = {}
    if bench.lines_emitted is not None:
        out["bench_lines_emitted"] = bench.lines_emitted
    else:
        why["bench_lines_emitted"] = "the bench counted no scans emitted"
    out["bench_fault_effects"] = sum(int(n) for f in bench.report
                                     for n in dict(f.get("effects", {})).values())
    acc = summary.get("line_accounting")
    names = ("lines_accounted", "lines_unaccounted", "onboard_lines_emitted", "onboard_lines_used",
             "onboard_lines_rejected", "emitted_mismatch")
    if not isinstance(acc, Mapping) or not all(k in acc for k in ("emitted", "used", "rejected", "lost")):
        why.update({name: "the onboard summary has no line_accounting {emitted, used, rejected, lost}"
                    for name in names})
        return FaultJudged(out, why)
    rejected = sum(int(n) for n in dict(acc["rejected"]).values())
    emitted, used, lost = int(acc["emitted"]), int(acc["used"]), int(acc["lost"])
    difference = emitted - (used + rejected + lost)
    out.update(lines_accounted=int(difference == 0), lines_unaccounted=difference,
               onboard_lines_emitted=emitted, onboard_lines_used=used, onboard_lines_rejected=rejected)
    dropped, silenced = (sum(int(f.get("effects", {}).get(e, 0)) for f in bench.report)
                         for e in ("scans_dropped", "scans_silenced"))
    reopen = int(acc.get("lost_across_reopen", 0) or 0)
    out["onboard_lost_across_reopen"] = reopen
    if bench.lines_emitted is not None:  # a silence's scans are in the stream's slots, never on the wire
        # the slots of a gap across a reopening mix scans unread in the dropped connection with scans never
        # streamed, which the wire cannot tell apart: they are not counted as emitted against the bench
        out["emitted_mismatch"] = emitted - reopen - (bench.lines_emitted + silenced)
    else:
        why["emitted_mismatch"] = why["bench_lines_emitted"]
    out.update(bench_scans_dropped=dropped, bench_scans_silenced=silenced,
               lost_mismatch=lost - (dropped + silenced))
    spoiled = sum(int(f.get("effects", {}).get(e, 0)) for f in bench.report for e in CORRUPT_EFFECTS)
    caught = sum(int(n) for reason, n in dict(acc["rejected"]).items() if reason in CORRUPT_REASONS)
    out.update(bench_scans_corrupted=spoiled, lines_rejected_corrupt=caught,
               corrupt_mismatch=caught - spoiled)
    return FaultJudged(out, why)


def _onboard_faults(summary: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    faults = summary.get("faults", [])
    if not isinstance(faults, list):
        return []
    return [f for f in faults if isinstance(f, Mapping) and "t_onboard_s" in f]


def names_fault(failure: str, fault: Mapping[str, Any]) -> bool:
    """True when the first cause of an onboard failure (before any '; then') names the fault's device and
    kind."""
    first = failure.split("; then ", 1)[0].lower()
    kind, target = str(fault["kind"]), str(fault["target"])
    words = NAMES.get(kind, (kind.replace("_", " "),))
    return any(w in first for w in words) and any(d in first for d in DEVICE_NAMES.get(target, (target,)))


NOTICE_SLACK_S = 0.05
"""An onboard fault seen this long before the bench ticked the fault's begin still counts as its notice
(the bench ticks an edge, then the device acts on it within one pass of its loop)."""


def seen_at_or_after(fault: Mapping[str, Any], begin_s: float) -> float | None:
    """The onboard time a fault the onboard saw is first known at or after begin_s: its first time when
    that is after begin_s, else its last (a kind seen before, e.g. lines_lost, and again after), else None."""
    first = float(fault["t_onboard_s"])
    if first >= begin_s:
        return first
    last = fault.get("last_onboard_s")
    if isinstance(last, int | float) and float(last) >= begin_s:
        return float(last)
    return None


def notice_metrics(summary: Mapping[str, Any], bench: BenchFaults) -> FaultJudged:
    """faults_scheduled, faults_noticed, fault_notice_s (and the clock it was measured on),
    failure_names_fault."""
    out: dict[str, Any] = {"faults_scheduled": len(bench.report)}
    why: dict[str, str] = {}
    begun_faults = [f for f in bench.report if f.get("index") in bench.begin_monotonic_s]
    failure = str(summary.get("device_failure") or "")
    if begun_faults and failure:
        first_fault = min(begun_faults, key=lambda f: float(f["begin_s"]))
        out["failure_names_fault"] = int(names_fault(failure, first_fault))
    else:
        why["failure_names_fault"] = ("the onboard named no device failure" if begun_faults
                                      else "no scheduled fault began during the run")
    seen = _onboard_faults(summary)
    begun = [f for f in bench.report if f.get("index") in bench.begin_monotonic_s]
    started = summary.get("started_monotonic_s")
    if begun and isinstance(started, int | float):
        first = min(begun, key=lambda f: float(f["begin_s"]))
        begin_onboard_s = bench.begin_monotonic_s[first["index"]] - float(started)
        after = [t for t in (seen_at_or_after(f, begin_onboard_s - NOTICE_SLACK_S) for f in seen)
                 if t is not None]
        out["faults_noticed"] = len(after)
        out["fault_notice_s"] = min(after) - begin_onboard_s if after else math.inf
        out["fault_notice_clock"] = "onboard"
        return FaultJudged(out, why)
    out["faults_noticed"] = len(seen)
    if not begun:
        why["fault_notice_s"] = "no scheduled fault began during the run"
        return FaultJudged(out, why)
    why["fault_notice_s"] = ("the onboard summary gives no started_monotonic_s (its clock's start on the "
                             "host's monotonic clock), so its fault times cannot be placed on the bench's")
    return FaultJudged(out, why)


def line_metrics(lines: Mapping[str, Sequence[LineResult]], records: Sequence[TravelRecord] | None,
                 bench: BenchFaults) -> FaultJudged:
    """lines_used_during_fault, fault_recover_s and alarms_from_flagged_lines."""
    out: dict[str, Any] = {}
    why: dict[str, str] = {}
    used = sorted(r.t_s for phase in lines.values() for r in phase)
    every = windows(bench.report)
    out["lines_used_during_fault"] = sum(_inside(t, every) for t in used)
    ended = [hi for lo, hi in windows(bench.report, reboot_s=0.0) if math.isfinite(hi)]
    if ended:
        end = max(ended)
        after = [t for t in used if t > end]
        out["fault_recover_s"] = after[0] - end if after else math.inf
    else:
        why["fault_recover_s"] = "no fault of the run ends (none scheduled, or one lasting to the end)"
    if records is None:
        why["alarms_from_flagged_lines"] = "the run has no slip stage (no alarm)"
        return FaultJudged(out, why)
    bad = windows(bench.report, CORRUPTING)
    flagged = {round(r.t_s, 6) for phase in lines.values() for r in phase if r.attitude_changed}
    out["alarms_from_flagged_lines"] = sum(
        1 for rec in records for alarm in rec.alarms if int(alarm.level) > 0
        and (rec.slip.rejected or round(rec.t_s, 6) in flagged or _inside(rec.t_s, bad)))
    return FaultJudged(out, why)


def fault_metrics(summary: Mapping[str, Any], lines: Mapping[str, Sequence[LineResult]],
                  records: Sequence[TravelRecord] | None, bench: BenchFaults) -> FaultJudged:
    """Every fault metric of a HIL run (scenarios.format.metrics) and the reasons of those it lacks."""
    out: dict[str, Any] = {}
    why: dict[str, str] = {}
    for part in (accounting_metrics(summary, bench), notice_metrics(summary, bench),
                 line_metrics(lines, records, bench)):
        out.update(part.metrics)
        why.update(part.unavailable)
    return FaultJudged(out, why)
