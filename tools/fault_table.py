"""Write the docs' fault table from a fault suite's output folder, so that the table is measured, not typed.

Reads DIR/suite.json and each run's result.json (its metrics and verdict) and the stated behaviour of
each run's scenario file (the paragraph of its leading comment that starts ``Stated behaviour:``, else
its description), and writes a Markdown page: one row per fault (fault, what the onboard does, time to
notice, time to recover, lines used / rejected / lost, exit code, verdict, failed criteria), with the
command that made the suite, the project's commit and the host's load.

    python tools/fault_table.py SUITE_DIR [--out docs/results/faults.md] [--command "rover-bench run ..."]

Exit 0 when the page was written (whatever the verdicts), 2 when the folder holds no suite.json.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import sys
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "docs" / "results" / "faults.md"
DEFAULT_COMMAND = "rover-bench run --suite=faults --out DIR --jobs 2"
STATED = "Stated behaviour:"
HEADING = re.compile(r"^[A-Z][^.:]{0,40}:(\s|$)")
"""A comment line that opens another paragraph ("What the wire cannot show: ..."), ending the stated one."""
COLUMNS = ("fault", "what the onboard does (stated)", "notice s", "recover s", "used / rejected / lost",
           "exit", "verdict", "failed criteria")


def stated_behaviour(source: Path, description: str = "") -> str:
    """The ``Stated behaviour:`` paragraph of a scenario file's leading comment (else its description)."""
    try:
        text = source.read_text(encoding="utf-8")
    except OSError:
        return description
    with contextlib.suppress(tomllib.TOMLDecodeError):
        description = str(tomllib.loads(text).get("scenario", {}).get("description") or description)
    comment = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        comment.append(line[1:].strip())
    para: list[str] = []
    for line in comment:
        if para and (not line or HEADING.match(line)):
            break
        if line.startswith(STATED) or para:
            para.append(line)
    found = " ".join(para)[len(STATED):].strip() if para else ""
    return found or description


def number(value: Any, digits: int = 2) -> str:
    """A metric as a table cell: '-' when absent, 'never' for inf."""
    if value is None or isinstance(value, str):
        return "-" if value is None else value
    if isinstance(value, float) and math.isinf(value):
        return "never"
    if isinstance(value, float) and math.isnan(value):
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) and not value.is_integer() else f"{value:g}"


def faults_of(result: Mapping[str, Any]) -> str:
    """The run's faults as 'target.kind' (from result.json's fault log), joined."""
    report = result.get("faults")
    items = report.get("report", report) if isinstance(report, Mapping) else report
    names = [f"{f['target']}.{f['kind']}" for f in items or () if isinstance(f, Mapping) and "kind" in f]
    return ", ".join(dict.fromkeys(names))


def source_path(run: Mapping[str, Any], repo: Path) -> Path:
    """The run's scenario file (relative paths from the repository)."""
    path = Path(str(run.get("source", "")))
    return path if path.is_absolute() else repo / path


def cell(text: str) -> str:
    """Text safe in a Markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|")


def row(run: Mapping[str, Any], result: Mapping[str, Any], repo: Path) -> list[str]:
    """One fault's row."""
    m = result.get("metrics", {})
    description = str(result.get("description") or run.get("scenario", ""))
    fault = faults_of(result) or str(run.get("name", ""))
    lines = " / ".join(number(m.get(k)) for k in ("onboard_lines_used", "onboard_lines_rejected",
                                                  "onboard_lines_lost"))
    failed = "; ".join(f"{f['metric']} {f.get('message', '')}".strip() for f in run.get("failed", ()))
    if run.get("verdict") == "error":
        failed = str(run.get("error") or "")[:160]
    return [f"`{fault}` ({run.get('name', '')})", stated_behaviour(source_path(run, repo), description),
            number(m.get("fault_notice_s")), number(m.get("fault_recover_s")), lines,
            number(m.get("onboard_exit_code")), str(run.get("verdict", "")).upper(), failed]


def load_result(run: Mapping[str, Any], suite_dir: Path) -> dict[str, Any]:
    """A run's result.json (its folder inside the suite's, else the path suite.json names); {} if none."""
    for path in (suite_dir / str(run.get("name", "")) / "result.json", Path(str(run.get("result", "")))):
        try:
            return dict(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, ValueError):
            continue
    return {}


def table(suite: Mapping[str, Any], suite_dir: Path, repo: Path = REPO) -> list[list[str]]:
    """Every run's row, in the suite's order."""
    return [row(run, load_result(run, suite_dir), repo) for run in suite.get("runs", ())]


def page(suite: Mapping[str, Any], rows: Sequence[Sequence[str]], command: str) -> str:
    """The Markdown page."""
    project, host, counts = suite.get("project", {}), suite.get("host", {}), suite.get("counts", {})
    tally = ", ".join(f"{n} {v}" for v, n in counts.items() if n)
    lines = [
        "# Fault catalogue: measured",
        "",
        "Generated by `python tools/fault_table.py` from the output of the fault suite "
        "(`scenarios/suites/faults.toml`, one run per file of `scenarios/library/faults/`); do not edit by "
        "hand. Each row is one scenario: its fault, the behaviour its file states, the times the judge "
        "measured (notice: from the fault's begin to the onboard's first fault seen, on its clock; recover: "
        "from the fault's end to the first line used after it, device time), the onboard's line accounting "
        "(used / rejected / lost), its exit code and the verdict of the file's criteria. What the metrics "
        "mean: [Scenarios](../scenarios.md).",
        "",
        f"- command: `{command}`",
        f"- commit: `{project.get('commit', 'unknown')}` (tree {project.get('tree', 'unknown')}, version "
        f"{project.get('version', 'unknown')})",
        f"- suite: {suite.get('verdict', '?')} ({tally}), wall {number(suite.get('wall_s'), 0)} s",
        f"- host: {cell(json.dumps(dict(host), sort_keys=True))}" if host else "- host: unknown",
        "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "|".join("---" for _ in COLUMNS) + "|",
    ]
    lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Read the suite folder, write the page."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("suite_dir", type=Path)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--command", default=DEFAULT_COMMAND, help="the command that made the suite")
    args = parser.parse_args(argv)
    try:
        suite = json.loads((args.suite_dir / "suite.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        print(f"fault_table: {args.suite_dir / 'suite.json'}: {exc}", file=sys.stderr)
        return 2
    rows = table(suite, args.suite_dir)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(page(suite, rows, args.command), encoding="utf-8")
    print(f"written: {args.out} ({len(rows)} faults)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
