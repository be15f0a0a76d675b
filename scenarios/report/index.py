"""``index.html`` of a suite: its verdict, then one row per run with its verdict and a link to its
report, every failed criterion with its measured value against its limit and by how much it missed, and
a thumbnail of the figure that shows it (from the run's report.json); a run that could not run is an
error row with its traceback. Made from suite.json alone: ``python -m scenarios.report.index DIR``
rewrites it for a suite folder.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from scenarios.report import html
from scenarios.report.criteria import limit_of, miss_of, number, unit_of, with_unit
from scenarios.report.run_report import REPORT_FILE, REPORT_INDEX, write_atomic, write_report_safely

INDEX_FILE = "index.html"
MAX_THUMBS = 3
"""Thumbnails per run at most (one per figure its failed criteria point at)."""


def _sidecar(folder: Path) -> dict[str, Any]:
    try:
        data = json.loads((folder / REPORT_INDEX).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _relative(path: Path, start: Path) -> str:
    try:
        return Path(os.path.relpath(path, start)).as_posix()
    except ValueError:  # another drive
        return path.resolve().as_uri()


def _failed_cell(row: Mapping[str, Any]) -> str:
    failed = row.get("failed") or []
    if row.get("verdict") in ("error", "notrun"):
        return f"<b>could not run:</b> {html.text((row.get('error') or 'no result').splitlines()[0][:400])}"
    if not failed:
        known = row.get("known_failure")
        listed = f"<br>known failure listed: {html.text(known)}" if known else ""
        return '<span class="muted">none</span>' + listed
    items = []
    for f in failed:
        metric = str(f.get("metric", ""))
        unit = unit_of(metric)
        value = f.get("measured")
        value = float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None
        missed = miss_of(value, str(f.get("op", "")), f.get("limit"), unit) or "failed"
        items.append(f"<li><code>{html.text(metric)}</code> measured "
                     f"<b>{html.text(with_unit(value, unit))}</b>, "
                     f"limit {html.text(limit_of(str(f.get('op', '')), f.get('limit'), unit))}: "
                     f"<b>{html.text(missed)}</b><br><span class=\"muted\">{html.text(f.get('text', ''))}"
                     + (f"; {html.text(f['note'])}" if f.get("note") else "") + "</span></li>")
    known = f"<br>known failure: {html.text(row['known_failure'])}" if row.get("known_failure") else ""
    return "<ul>" + "".join(items) + "</ul>" + known


def _thumbs_cell(row: Mapping[str, Any], folder: Path, report_href: str) -> str:
    side = _sidecar(folder)
    if not side:
        return '<span class="muted">no figures: the run wrote no report.json</span>'
    figures = {f["name"]: f for f in side.get("figures", []) if isinstance(f, Mapping)}
    if row.get("verdict") in ("error", "notrun"):
        return '<span class="muted">no figure: the run could not run (its traceback is below)</span>'
    figure_of = side.get("criteria_figures", {})
    wanted = [figure_of.get(str(f.get("metric")), "criteria") for f in row.get("failed") or []]
    if not wanted:
        return '<span class="muted">-</span>'
    out, seen = [], []
    for name in wanted:
        if name in seen or len(seen) >= MAX_THUMBS:
            continue
        seen.append(name)
        fig = figures.get(name)
        if fig is None or not fig.get("thumbnail"):
            reason = fig.get("reason") if fig else "not made"
            out.append(f'<p class="unavailable">{html.text(name)}: {html.text(reason or "not made")}</p>')
            continue
        out.append(f'<a href="{html.text(report_href)}#fig-{html.text(name)}">'
                   f'{html.image(str(fig["thumbnail"]), str(fig.get("title", name)), "thumb")}</a>'
                   f'<br><span class="muted">{html.text(fig.get("title", name))}</span>')
    return '<div class="thumbs">' + "<br>".join(out) + "</div>"


def run_row(row: Mapping[str, Any], index_dir: Path) -> tuple[list[str], str]:
    """The cells of one run's row and its class."""
    folder = Path(str(row.get("folder", "")))
    verdict = str(row.get("verdict", "error"))
    report = folder / REPORT_FILE
    href = _relative(report, index_dir)
    name = html.text(row.get("name", folder.name))
    link = (f'<a href="{html.text(href)}">{name}</a>' if report.is_file()
            else f'{name} <span class="muted">(no report)</span>')
    detail = (f'{html.text(row.get("scenario"))}, seed {html.text(row.get("seed"))}, '
              f'{html.text(row.get("mode"))}, {number(row.get("wall_s"), 3)} s')
    cells = [f"{link}<br><span class=\"muted\">{detail}</span>", html.badge(verdict),
             f'{html.text(row.get("criteria_passed", 0))} / {html.text(row.get("criteria", 0))}',
             _failed_cell(row), _thumbs_cell(row, folder, href)]
    cls = {"fail": "failed", "xpass": "failed", "error": "errored", "notrun": "errored"}.get(verdict, "")
    return cells, cls


def traceback_row(row: Mapping[str, Any]) -> str:
    """The traceback of a run that could not run, as a row under it (empty for the others)."""
    if not row.get("traceback"):
        return ""
    return html.preformatted(str(row["traceback"]), f"Traceback of {row.get('name')} (from its run.log)",
                             open_=True)


def _in_short(row: Mapping[str, Any]) -> str:
    """Why a run did not pass, in one line."""
    if row.get("verdict") in ("error", "notrun"):
        return "could not run"
    said = "; ".join(f"{f.get('metric')} {f.get('message')}" for f in row.get("failed") or [])
    return said or "a known failure passed"


def build_index(document: Mapping[str, Any], index_dir: Path) -> str:
    """The index page of a suite.json document."""
    suite = document.get("suite") or {}
    verdict = str(document.get("verdict", "error"))
    counts = document.get("counts") or {}
    said = ", ".join(f"{n} {v}" for v, n in counts.items() if n)
    runs = document.get("runs") or []
    failing = [r for r in runs if r.get("verdict") in ("fail", "xpass", "error", "notrun")]
    lines = [f"{r.get('name')}: {_in_short(r)}" for r in failing]
    summary = ("every run passed" if verdict == "pass"
               else f"{len(failing)} of {len(runs)} runs did not pass: " + " | ".join(lines))
    project, host = document.get("project") or {}, document.get("host") or {}
    rows = [run_row(r, index_dir) for r in runs]
    body = [f"<h1>Suite {html.text(suite.get('name'))} {html.badge(verdict)}</h1>",
            f'<p class="muted">{html.text(suite.get("description") or "")}</p>',
            f'<div class="verdict {html.text(verdict)}">{html.badge(verdict)} {html.text(summary)}</div>',
            html.key_values([("runs", f"{len(runs)}: {said}"), ("exit code", document.get("exit_code")),
                             ("wall time", f"{number(document.get('wall_s'), 3)} s on {suite.get('jobs')} "
                                           f"jobs (the runs' own {number(document.get('runs_wall_s'), 3)} "
                                           "s)"),
                             ("suite file", suite.get("source")),
                             ("project", f"rover-bench {project.get('version')} commit "
                                         f"{project.get('commit')} ({project.get('tree')})"),
                             ("host", f"{host.get('cpu_count')} cores, load {host.get('loadavg_1_5_15')} at "
                                      f"{host.get('started_utc')}")]),
            "<h2>Runs</h2>",
            html.table(["run", "verdict", "criteria passed", "failed criteria: measured, limit, missed by",
                        "the figure that shows it"], [c for c, _ in rows], [k for _, k in rows],
                       below=[traceback_row(r) for r in runs]),
            '<p class="muted">Each run\'s name opens its report; a thumbnail opens the figure in it. Files: '
            '<a href="suite.json">suite.json</a>, <a href="junit.xml">junit.xml</a>.</p>']
    return html.page(f"suite {suite.get('name')}: {verdict.upper()}", body)


def write_error_reports(document: Mapping[str, Any]) -> None:
    """Rewrite the report of each run that could not run with the traceback of its log (the suite's);
    a suite stopped by a signal writes none (it ends at once; a run that wrote none says so in the index)."""
    if document.get("stopped_by"):
        return
    for row in document.get("runs") or []:
        if row.get("verdict") in ("error", "notrun") and row.get("folder"):
            folder = Path(str(row["folder"]))
            if folder.is_dir():
                write_report_safely(folder, traceback=str(row.get("traceback") or ""))


def write_index(out_dir: Path, document: Mapping[str, Any]) -> Path:
    """``out_dir/index.html`` of a suite (the reports of its error rows first); returns its path."""
    out_dir = Path(out_dir)
    write_error_reports(document)
    path = out_dir / INDEX_FILE
    write_atomic(path, build_index(document, out_dir))
    return path


def write_index_safely(out_dir: Path, document: Mapping[str, Any]) -> Path | None:
    """``write_index``, never raising (the suite's verdict and exit code stand without the page)."""
    try:
        return write_index(out_dir, document)
    except Exception as exc:
        print(f"rover-bench: warning: index.html not written in {out_dir}: {type(exc).__name__}: {exc}",
              file=sys.stderr)
        return None


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m scenarios.report.index DIR``: (re)write DIR/index.html from DIR/suite.json."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m scenarios.report.index SUITE_DIR", file=sys.stderr)
        return 2
    out = Path(args[0])
    try:
        document = json.loads((out / "suite.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        print(f"error: {out / 'suite.json'}: {exc}", file=sys.stderr)
        return 2
    print(write_index(out, document))
    return 0


if __name__ == "__main__":
    sys.exit(main())
