"""Every metric a runner can produce, declared once: criteria may name only these, checked at load time.

The runners (scenarios.runners) and the judges (scenarios.judging) produce metrics under these names;
``scenarios.cli.main.execute`` refuses a run whose metrics are not all declared here, so the list stays
true. ``needs`` says what a scenario must set for the metric to exist: ``slip`` (``[estimator] slip =
true``) or ``hil`` (``mode = "hil"``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from estimator.protocols.telemetry import LEVEL_THRESHOLDS


@dataclass(frozen=True)
class Metric:
    """One metric: what it measures, whether it is a number a criterion can judge, and what it needs."""

    doc: str
    numeric: bool = True
    needs: str = ""


NEEDS = {"": "every run", "slip": "[estimator] slip = true", "hil": 'mode = "hil"',
         "line_travel": 'a campaign with measure = "line_travel"'}
"""What each ``needs`` value asks of the scenario, in words."""

_LEVELS = ("caution", "warning", "stuck")
_ALARMS = {f"{level}_{name}": Metric(text.format(level=level), needs="slip")
           for level, threshold in zip(_LEVELS, (f"{v:g}" for v in LEVEL_THRESHOLDS.values()), strict=True)
           for name, text in (("delay_s", "worst delay of the {level} alarm rising after the true slip "
                                          "passes " + threshold + ", s (inf: never)"),
                              ("rises", "{level} alarm rises judged against the truth"),
                              ("clear_delay_s", "worst delay of the {level} alarm clearing after the truth "
                                                "falls below its threshold - hysteresis, s"))}
_MESH = {f"{kind}_{name}": Metric(f"{text} ({kind})")
         for kind in ("compensated", "uncompensated")
         for name, text in (("mesh_error_mm", "mean |Z - Z'| of the moving scan on the standing mesh, mm"),
                            ("mesh_error_std_mm", "std of Z - Z' against the standing mesh, mm"),
                            ("mesh_points", "moving points inside the paper's region"))}

FAULT_METRICS: Mapping[str, Metric] = {
    "onboard_exit_code": Metric("exit code of rover-onboard (0: plan done, 3: ended on a device fault)",
                                needs="hil"),
    "onboard_failure": Metric("the onboard's device failure, its true cause first (empty: none)",
                              numeric=False, needs="hil"),
    "metrics_unavailable": Metric("metric -> why this run could not produce it", numeric=False),
    "lines_accounted": Metric("1 when the onboard's line_accounting holds exactly: emitted = used + "
                              "rejected (every reason) + lost, else 0", needs="hil"),
    "lines_unaccounted": Metric("emitted - (used + rejected + lost) of the onboard's line_accounting, lines",
                                needs="hil"),
    "onboard_lines_emitted": Metric("scans the sensor emitted, as the onboard counts them from the wire",
                                    needs="hil"),
    "onboard_lines_used": Metric("lines the onboard used (reference and moving)", needs="hil"),
    "onboard_lines_rejected": Metric("lines the onboard rejected, every reason", needs="hil"),
    "bench_lines_emitted": Metric("scans the bench's LRF emulator emitted to the stream", needs="hil"),
    "emitted_mismatch": Metric("onboard_lines_emitted - onboard_lost_across_reopen - (bench_lines_emitted + "
                               "bench_scans_silenced): the stream's slots the onboard counts beyond the "
                               "bench's, lines", needs="hil"),
    "onboard_lost_across_reopen": Metric("of the onboard's lines lost, those of gaps across a reopening of "
                                         "the LRF's port (unread or never streamed: the wire cannot tell)",
                                         needs="hil"),
    "bench_scans_dropped": Metric("scans the bench's faults dropped on the wire (the fault log's "
                                  "scans_dropped)", needs="hil"),
    "bench_scans_silenced": Metric("scans a silence of the sensor swallowed (never sent, their slots in "
                                   "the stream's timestamps)", needs="hil"),
    "lost_mismatch": Metric("the onboard's lines lost on the wire - (bench_scans_dropped + "
                            "bench_scans_silenced), lines", needs="hil"),
    "bench_fault_effects": Metric("everything the bench's faults did, summed over the fault log's effects "
                                  "(> 0: the fault acted)", needs="hil"),
    "bench_scans_corrupted": Metric("scans the bench's faults spoiled: bit-flipped, truncated, answered 0M "
                                    "or duplicated (the fault log's effects)", needs="hil"),
    "lines_rejected_corrupt": Metric("lines the onboard rejected as spoiled: checksum, truncated, unstable, "
                                     "bad_status, undecodable, duplicate", needs="hil"),
    "corrupt_mismatch": Metric("lines_rejected_corrupt - bench_scans_corrupted (0: each spoiled scan "
                               "caught, and no other), lines", needs="hil"),
    "faults_origin_s": Metric("simulated time the fault plan was armed (the onboard's first command), s "
                              "(NaN: never armed)", needs="hil"),
    "faults_scheduled": Metric("faults of the scenario placed on the run's time line", needs="hil"),
    "faults_noticed": Metric("faults the onboard's summary names (from the first fault's begin on, when its "
                             "clock can be placed)", needs="hil"),
    "fault_notice_s": Metric("from the first fault's begin to the onboard's first fault seen at or after it "
                             "(a kind seen before it: its last time), on the onboard's clock placed on the "
                             "host's, s (inf: never noticed)", needs="hil"),
    "fault_notice_clock": Metric("the clock fault_notice_s is measured on (onboard)", numeric=False,
                                 needs="hil"),
    "failure_names_fault": Metric("1 when the first cause of the onboard's device failure names the first "
                                  "fault's device and kind, else 0", needs="hil"),
    "fault_recover_s": Metric("device time from the last fault's end to the first line the onboard used "
                              "after it, s (inf: none)", needs="hil"),
    "lines_used_during_fault": Metric("lines the onboard used whose device time lies inside a fault's window",
                                      needs="hil"),
    "alarms_from_flagged_lines": Metric("slip alarms on a line inside a data-corrupting fault's window (the "
                                        "bench's log) or on a line the onboard flagged (slip rejected or "
                                        "attitude changed); must be 0", needs="hil"),
}
"""The metrics of the faults and of the onboard's end (scenarios.judging.fault_metrics, runners.hil)."""

COMMAND_METRICS: Mapping[str, Metric] = {
    "commands_scheduled": Metric("ground commands of the scenario's [[commands]]", needs="hil"),
    "commands_sent": Metric("scheduled commands the bench sent, signed, to the run's command relay when due",
                            needs="hil"),
    "commands_answered": Metric("sent commands whose command_reply reached the run's recorder", needs="hil"),
    "commands_accepted": Metric("scheduled commands the onboard accepted and executed (their reply)",
                                needs="hil"),
    "commands_refused": Metric("scheduled commands the onboard refused (their reply, any reason)",
                               needs="hil"),
    "commands_unanswered": Metric("sent commands with no reply on the recorded downlink", needs="hil"),
    "command_held_max_s": Metric("longest time the relay held a scheduled command before passing it on (the "
                                 "uplink delay it met), s at the run's pace (0: none sent)", needs="hil"),
    "command_held_min_s": Metric("shortest such hold, s at the run's pace (0: none sent)", needs="hil"),
    "command_reply_max_s": Metric("longest time from a scheduled command leaving the relay for the onboard "
                                  "to its reply reaching the recorder, simulated s (inf: one unanswered)",
                                  needs="hil"),
}
"""The scheduled commands' metrics (scenarios.runners.link_commands, from HIL runs with the run's link)."""

METRICS: Mapping[str, Metric] = {
    "reference_lines": Metric("scan lines of the standing reference sweep"),
    "moving_lines": Metric("scan lines of the moving part that reached the estimator"),
    "lines_expected": Metric("scan lines the LRF produced during the moving part"),
    "lines_lost": Metric("lines_expected - moving_lines (never negative)"),
    **_MESH,
    "compensated_over_uncompensated": Metric("compensated / uncompensated mesh error"),
    "mesh_error": Metric("why the standing mesh could not be built (only when it could not)", numeric=False),
    "compensated_truth_error_mm": Metric("mean eq.-2 error of compensated points against the true hits, mm"),
    "pitch_min_deg": Metric("lowest true pitch during the moving part"),
    "pitch_max_deg": Metric("highest true pitch during the moving part"),
    "roll_min_deg": Metric("lowest true roll during the moving part"),
    "roll_max_deg": Metric("highest true roll during the moving part"),
    "sim_s": Metric("simulated time at the end of the run, s"),
    "wall_s": Metric("wall time of the run, s"),
    "real_time_factor": Metric("sim_s / wall_s"),
    "slip_rmse": Metric("filtered slip ratio against the true slip on the driving lines from 3 s after the "
                        "wheels first turn, leaving out 1.5 s after each jump", needs="slip"),
    "slip_valid_fraction": Metric("share of moving lines with a finite slip estimate", needs="slip"),
    "false_alarms": Metric("alarms raised before the true slip passes caution - hysteresis", needs="slip"),
    "false_cautions": Metric("false alarms that rose to caution (the truth below 0.3 - hysteresis for 2 s "
                             "before)", needs="slip"),
    "false_warnings": Metric("false alarms that rose to warning (the truth below 0.5 - hysteresis for 2 s "
                             "before)", needs="slip"),
    "false_stuck": Metric("false alarms that rose to stuck (the truth below 0.9 - hysteresis for 2 s before)",
                          needs="slip"),
    "warning_delay_m": Metric("worst commanded travel from the true slip passing 0.5 to the warning, m "
                              "(negative: early; inf: never; 0 without such a rise)", needs="slip"),
    "stuck_delay_m": Metric("worst commanded travel from the true slip passing 0.9 to the stuck alarm, m "
                            "(negative: early; inf: never; 0 without such a rise)", needs="slip"),
    "oracle_warning_delay_m": Metric("warning_delay_m of the best detector for the run's own lines: a CUSUM "
                                     "on the known pre- and post-change slip at the onboard's false-alarm "
                                     "rate (scenarios.judging.slip_oracle), m", needs="slip"),
    "oracle_stuck_delay_m": Metric("stuck_delay_m of that CUSUM oracle, m", needs="slip"),
    "oracle_line_noise_mm": Metric("std of the per-line travel about the true slip's, the noise the oracle "
                                   "is told, mm", needs="slip"),
    "travel_rmse_mm": Metric("per-line position against the truth, mm", needs="slip"),
    "travel_valid_fraction": Metric("share of moving lines with a valid travel estimate", needs="slip"),
    **_ALARMS,
    "alarm_clear_delay_s": Metric("worst clearing delay of every level, s", needs="slip"),
    "alarm_clears": Metric("alarm clearings judged against the truth", needs="slip"),
    "slip_sigma_coverage": Metric("share of the judged lines whose slip lies within 2 sigma of the truth "
                                  "(0.95 for an honest sigma)", needs="slip"),
    "slip_jumps": Metric("jumps of the true slip profile", needs="slip"),
    "truth_blocked_s": Metric("time the terrain held the rover beyond the imposed slip (its own slip is the "
                              "truth there), s", needs="slip"),
    "speed": Metric("requested HIL pace (simulated s per wall s)", needs="hil"),
    "physics_steps": Metric("physics steps of the paced world", needs="hil"),
    "max_lag_s": Metric("largest lag of the paced world behind the requested pace, s", needs="hil"),
    "loop_passes": Metric("passes of the HIL pacing loop", needs="hil"),
    "drive_start_s": Metric("simulated time the wheels were first driven, s", needs="hil"),
    "lockstep_waits": Metric("replies of the onboard the HIL world waited for (bench/hil/lockstep.py)",
                             needs="hil"),
    "lockstep_timeouts": Metric("waits for the onboard that ran out of wall time (0: every reply came)",
                                needs="hil"),
    "lockstep_unexpected_commands": Metric("command frames that came while no reply was due", needs="hil"),
    "attitude_interface": Metric("where the onboard read the AMU (can or serial)", numeric=False,
                                 needs="hil"),
    "onboard_lines_lost": Metric("lines the onboard program counted as lost", needs="hil"),
    "onboard_device_errors": Metric("device errors the onboard program counted", needs="hil"),
    "onboard_stopped_by": Metric("why the onboard program stopped", numeric=False, needs="hil"),
    **FAULT_METRICS,
    **COMMAND_METRICS,
    "line_rmse_mm": Metric("RMSE of the per-line travel error (Figure 15), mm", needs="line_travel"),
    "line_p95_mm": Metric("95th percentile of the per-line |travel error|, mm", needs="line_travel"),
    "line_within_10mm": Metric("share of the lines within 10 mm", needs="line_travel"),
    "line_invalid": Metric("lines without an estimate", needs="line_travel"),
    "line_count": Metric("lines matched", needs="line_travel"),
    "line_median_ms": Metric("median time of one match, ms", needs="line_travel"),
    "line_p99_ms": Metric("99th percentile time of one match, ms", needs="line_travel"),
}
"""Every metric by name."""

CRITERION_METRICS = tuple(name for name, metric in METRICS.items() if metric.numeric)
"""The metrics a criterion may judge (the numeric ones)."""


def undeclared(names: Iterable[str]) -> list[str]:
    """Names not declared in METRICS (a runner that produces one is out of step with this list)."""
    return sorted(set(names) - set(METRICS))


def unavailable(metric: str, *, slip: bool, mode: str, measure: str | None = "scenario") -> str:
    """Why a scenario's runs cannot produce ``metric`` (empty when they can; measure None: not known)."""
    needs = METRICS[metric].needs if metric in METRICS else ""
    if (needs == "slip" and not slip) or (needs == "hil" and mode != "hil") or (
            needs == "line_travel" and measure not in (None, "line_travel")):
        return f"{metric!r} is produced only with {NEEDS[needs]}"
    if measure == "line_travel" and metric not in LINE_TRAVEL_METRICS:
        return (f"{metric!r} is not produced by a campaign with measure = \"line_travel\", which produces "
                f"{', '.join(LINE_TRAVEL_METRICS)}; give the campaign its own [[criteria]]")
    return ""


LINE_TRAVEL_METRICS = ("moving_lines", *(name for name, m in METRICS.items() if m.needs == "line_travel"))
"""What a campaign with measure = "line_travel" produces (scenarios.campaigns.execute.line_travel)."""
