"""What a suite tells its user: a line per finished run (or a progress bar on a terminal), the summary
table at the end, and suite.json with every run's verdict, failed criteria, times and folder."""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

from scenarios.suite.execute import LOG_FILE, Outcome
from scenarios.suite.junit import limit_text, measured_text
from scenarios.suite.provenance import source_version

SUITE_FILE = "suite.json"
JUNIT_FILE = "junit.xml"
VERDICTS = ("pass", "fail", "error", "xfail", "xpass", "notrun")
"""A run's verdicts: xfail is a known failure that failed (the suite passes), xpass one that passed
(the suite fails: the entry must go); notrun, a run a stopped suite never started."""
TABLE_WIDTH = 90
"""Widest 'failed criteria' cell of the summary table (suite.json has them whole)."""


def failed_criteria(outcome: Outcome) -> list[dict[str, Any]]:
    """The failed criteria of a run: metric, text, measured value, operator, limit, message."""
    if outcome.result is None:
        return []
    return [{"metric": c.metric, "text": c.text, "measured": c.value, "op": c.op, "limit": c.threshold,
             "note": c.note, "message": f"measured {measured_text(c)}, limit {limit_text(c)}"}
            for c in outcome.result.criteria if not c.passed]


def run_record(outcome: Outcome) -> dict[str, Any]:
    """A run's row of suite.json."""
    run, result = outcome.run, outcome.result
    return {
        "name": run.name, "scenario": run.scenario.name, "source": run.scenario.source,
        "seed": run.scenario.seed, "mode": run.scenario.mode, "overrides": dict(run.overrides),
        "verdict": outcome.verdict, "exit_code": outcome.exit_code,
        "criteria_passed": sum(c.passed for c in result.criteria) if result else 0,
        "criteria": len(result.criteria) if result else 0,
        "failed": failed_criteria(outcome), "error": outcome.error,
        "known_failure": outcome.extra.get("known_failure"),
        "traceback": outcome.traceback or None,
        "wall_s": outcome.wall_s, "process_wall_s": outcome.process_wall_s,
        "result_s": outcome.extra.get("result_s"), "started_s": outcome.started_s,
        "start": outcome.extra.get("start"),
        "folder": str(outcome.folder), "result": str(outcome.folder / "result.json"),
        "log": str(outcome.folder / LOG_FILE),
        "command": ["rover-bench", *outcome.command[3:]],
    }


def exit_code(outcomes: Sequence[Outcome]) -> int:
    """0 every run passed (or failed as known), 1 a run failed (or a known failure passed), 3 a run could
    not run (3 wins over 1)."""
    verdicts = {o.verdict for o in outcomes}
    return 3 if verdicts & {"error", "notrun"} else (1 if verdicts & {"fail", "xpass"} else 0)


def counts(outcomes: Sequence[Outcome]) -> dict[str, int]:
    """Runs by verdict."""
    return {v: sum(o.verdict == v for o in outcomes) for v in VERDICTS}


def suite_document(outcomes: Sequence[Outcome], head: Mapping[str, Any], wall_s: float,
                   host: Mapping[str, Any]) -> dict[str, Any]:
    """The suite.json document."""
    code = exit_code(outcomes)
    runs_wall = sum(o.wall_s for o in outcomes)
    processes_wall = sum(o.process_wall_s for o in outcomes)
    return {
        "suite": dict(head), "verdict": {0: "pass", 1: "fail", 3: "error"}[code], "exit_code": code,
        "counts": counts(outcomes), "wall_s": wall_s, "runs_wall_s": runs_wall,
        "wall_over_runs": wall_s / runs_wall if runs_wall > 0 else None,
        "processes_wall_s": processes_wall,
        "wall_over_processes": wall_s / processes_wall if processes_wall > 0 else None,
        "project": source_version(), "host": dict(host),
        "runs": [run_record(o) for o in outcomes],
    }


def plain_mode(stream: TextIO | None = None) -> bool:
    """Plain lines (no progress bar): in CI (CI=true) or when stdout is not a terminal."""
    stream = stream or sys.stdout
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes") or not stream.isatty()


def done_line(outcome: Outcome, index: int, total: int) -> str:
    """One finished run: ``[2/3] FAIL  name  12.3 s  metric measured X, limit op Y``."""
    verdict = outcome.verdict.upper()
    detail = "; ".join(f"{f['metric']} {f['message']}" for f in failed_criteria(outcome))
    if outcome.verdict in ("error", "notrun"):
        detail = (outcome.error or "")[:200]
    elif outcome.verdict in ("xfail", "xpass"):
        detail = f"known failure ({outcome.extra['known_failure']})" + (f": {detail}" if detail else
                                                                         ": passed, remove the entry")
    return f"[{index}/{total}] {verdict:<5} {outcome.run.name}  {outcome.wall_s:.1f} s" + (
        f"  {detail}" if detail else "")


class Progress:
    """Progress of a suite: a tqdm bar on a terminal, else one plain line per finished run."""

    def __init__(self, total: int, stream: TextIO | None = None) -> None:
        self.total, self.done = total, 0
        self.stream = stream or sys.stdout
        self.bar: Any = None
        if not plain_mode(self.stream):
            from tqdm import tqdm

            tqdm.monitor_interval = 0  # no monitor thread: the bar moves when a run ends, never stuck
            self.bar = tqdm(total=total, unit="run", file=self.stream, dynamic_ncols=True, leave=False)

    def finished(self, outcome: Outcome) -> None:
        """Report one finished run."""
        self.done += 1
        line = done_line(outcome, self.done, self.total)
        if self.bar is None:
            print(line, file=self.stream, flush=True)
        else:
            self.bar.write(line, file=self.stream)
            self.bar.set_postfix_str(outcome.run.name, refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.close()


def _failed_text(outcome: Outcome) -> str:
    if outcome.verdict in ("error", "notrun"):
        return (outcome.error or "could not run").splitlines()[0][:80]
    text = "; ".join(f"{f['metric']} {f['message']}" for f in failed_criteria(outcome)) or "-"
    return text if len(text) <= TABLE_WIDTH else text[: TABLE_WIDTH - 3] + "..."


def summary_table(outcomes: Sequence[Outcome]) -> str:
    """The table printed at the end: run, verdict, failed criteria, wall s."""
    rows = [("run", "verdict", "failed criteria", "wall s")]
    rows += [(o.run.name, o.verdict.upper(), _failed_text(o), f"{o.wall_s:.1f}") for o in outcomes]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = [f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:<{widths[2]}}  {r[3]:>6}" for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def final_line(outcomes: Sequence[Outcome], wall_s: float, out_dir: Path) -> str:
    """The last line: counts, the suite's wall time against the runs' own, where the files went."""
    n = counts(outcomes)
    runs_wall = sum(o.wall_s for o in outcomes)
    verdict = {0: "PASS", 1: "FAIL", 3: "ERROR"}[exit_code(outcomes)]
    known = f", {n['xfail']} known failures" if n["xfail"] else ""
    known += f", {n['xpass']} known failures passed" if n["xpass"] else ""
    known += f", {n['notrun']} not run" if n["notrun"] else ""
    return (f"{verdict}  {n['pass']} passed, {n['fail']} failed, {n['error']} errors{known} "
            f"in {wall_s:.1f} s "
            f"(runs' own {runs_wall:.1f} s); {out_dir / SUITE_FILE}, {out_dir / JUNIT_FILE}")
