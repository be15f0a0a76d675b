"""``report.html`` of one run: the verdict and every criterion on top, the paper beside the run where the
scenario reproduces one of its results, the figures of what the run folder holds, the provenance last.

Written after the run has ended (``rover-bench run`` once result.json is written; a suite for the runs
that could not run, with their traceback). Beside it ``report.json`` lists the figures made (or why not)
with a small thumbnail of each, which the suite's index shows for a failed criterion.
"""

from __future__ import annotations

import io
import json
import sys
import time
import traceback as tb
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scenarios.report import html
from scenarios.report.aside import draw_all
from scenarios.report.criteria import number, shown, unit_of
from scenarios.report.data import RunData
from scenarios.report.figures import FIGURES, FigureSpec, NotApplicable, Unavailable, figure_for
from scenarios.report.paper import paper_rows

REPORT_FILE = "report.html"
REPORT_INDEX = "report.json"
"""Beside report.html: its verdict, the figures made (thumbnails) or why not, which figure shows a metric."""
THUMB_WIDTH_PX = 420
"""Width of the thumbnails the index shows."""
PNG_COMPRESS_LEVEL = 6
"""zlib level of the page's PNGs (Pillow's default; lower is faster to write and larger)."""
RUN_FILES = ("result.json", "run.log", "recording.mcap", "reconstruction.npz", "truth.npz", "faults.json",
             "onboard/summary.json", "onboard/onboard.log")


@dataclass
class Made:
    """One figure of the page: its image (PNG bytes and a thumbnail) or why it is not there."""

    name: str
    title: str
    caption: str
    png: bytes = b""
    thumb: bytes = b""
    reason: str = ""
    applies: bool = True
    seconds: float = 0.0


def verdict_of(result: Mapping[str, Any]) -> str:
    """pass, fail or error from a result.json document."""
    if result.get("error"):
        return "error"
    return "pass" if result.get("passed") else "fail"


def make_figures(data: RunData, aside: bool = True) -> list[Made]:
    """Every figure of the page, each drawn from what the run holds (never raising), in FIGURES' order;
    with ``aside`` shared with a forked helper where it can be had (scenarios.report.aside: the same
    figures)."""
    return draw_all(data, FIGURES, draw_one, helper=aside)


def draw_one(spec: FigureSpec, data: RunData) -> Made:
    """One figure of the page (or why it is not there), timed."""
    made = Made(spec.name, spec.title, spec.caption)
    start = time.perf_counter()
    try:
        made.png, made.thumb = render(spec.draw(data))
    except NotApplicable as exc:
        made.applies, made.reason = False, str(exc)
    except Unavailable as exc:
        made.reason = str(exc)
    except Exception as exc:  # a figure that breaks says so on the page; the report still comes out
        made.reason = f"the figure failed: {type(exc).__name__}: {exc}"
    made.seconds = time.perf_counter() - start
    return made


def render(fig: Any) -> tuple[bytes, bytes]:
    """A figure drawn once by Agg at its own dpi: its PNG and the thumbnail, both from the one bitmap (opaque
    RGB: the figures' background is white, so a quarter fewer bytes to compress than savefig's RGBA)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    image = image.convert("RGB")
    return _png_bytes(image), _png_bytes(_scaled(image))


def _png_bytes(image: Any) -> bytes:
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
    return buffer.getvalue()


def _scaled(image: Any, width_px: int = THUMB_WIDTH_PX) -> Any:
    from PIL import Image

    image = image.copy()
    image.thumbnail((width_px, width_px * 4), Image.Resampling.LANCZOS)
    return image


def _criteria_section(result: Mapping[str, Any], made: Sequence[Made]) -> list[str]:
    criteria = result.get("criteria") or []
    available = [m.name for m in made if m.png]
    passed = sum(bool(c.get("passed")) for c in criteria)
    rows, classes = [], []
    for i, c in enumerate(criteria, 1):
        s = shown(c)
        figure = figure_for(s.metric, available)
        see = (f'<a href="#fig-{figure}">{html.text(figure.replace("_", " "))}</a>'
               if figure in available else "")
        note = f'<br><span class="muted">{html.text(s.note)}</span>' if s.note else ""
        detail = html.text(s.miss) + note
        rows.append([str(i), html.badge("pass" if s.passed else "fail"), html.text(s.text),
                     f"<code>{html.text(s.metric)}</code>", html.text(s.measured), html.text(s.limit),
                     detail, see])
        classes.append("" if s.passed else "failed")
    head = [f"<h2>Criteria: {passed} of {len(criteria)} passed</h2>"]
    if not criteria:
        return [*head, '<p class="muted">No criterion was judged.</p>']
    return [*head, html.table(["#", "verdict", "criterion", "metric", "measured", "limit", "missed by",
                               "figure"], rows, classes, numeric=(0,))]


def _error_section(result: Mapping[str, Any], traceback: str) -> list[str]:
    if not result.get("error") and not traceback:
        return []
    out = ["<h2>Error: the run could not run to its end</h2>",
           html.preformatted(str(result.get("error") or ""))]
    if traceback:
        out.append(html.preformatted(traceback, "Traceback", open_=True))
    else:
        out.append('<p class="muted">The traceback, if any, went to the command\'s standard error (a suite '
                   "keeps it in the run's run.log and in this page).</p>")
    return out


def _paper_section(data: RunData) -> list[str]:
    scenario = str(data.result.get("scenario", ""))
    if not data.metrics:
        return []
    found = paper_rows(scenario, data.metrics, data.arrays if scenario == "slip_ramp" else None)
    if found is None:
        return []
    title, rows = found
    overrides = ((data.result.get("provenance") or {}).get("scenario") or {}).get("overrides")
    note = (f'<p class="muted">This run changed the scenario ({html.text(overrides)}): the comparison '
            "holds for the paper's setting only.</p>" if overrides else "")
    return [f"<h2>The paper beside the run: {html.text(title)}</h2>", note,
            html.table(["quantity", "where in the paper", "the paper", "this run"],
                       [[html.text(r.quantity), html.text(r.source), html.text(r.paper), html.text(r.run)]
                        for r in rows])]


def _figures_section(made: Sequence[Made]) -> list[str]:
    out = ["<h2>Figures</h2>"]
    for m in made:
        if not m.applies:
            continue
        out.append(f'<section id="fig-{m.name}"><h3>{html.text(m.title)}</h3>')
        out.append(html.image(html.png_uri(m.png), m.title) if m.png else html.unavailable(m.reason))
        out.append(f'<p class="caption">{html.text(m.caption)}</p></section>')
    skipped = [f"{m.title.split(' (')[0].lower()}: {m.reason}" for m in made if not m.applies]
    if skipped:
        out.append(f'<p class="muted">Not in this run: {html.text("; ".join(skipped))}.</p>')
    return out


def _metrics_section(metrics: Mapping[str, Any]) -> list[str]:
    if not metrics:
        return []
    rows = [[f"<code>{html.text(k)}</code>", html.text(_value_text(v)), html.text(unit_of(k))]
            for k, v in metrics.items()]
    return ["<details><summary>Every metric of the run</summary>",
            html.table(["metric", "value", "unit"], rows), "</details>"]


def _value_text(value: Any) -> str:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return number(value, 6)
    return json.dumps(value) if isinstance(value, Mapping | list) else str(value)


def _provenance_section(result: Mapping[str, Any]) -> list[str]:
    prov = result.get("provenance")
    if not isinstance(prov, Mapping):
        return ["<h2>Provenance</h2>", '<p class="muted">The result has no provenance.</p>']
    project, scenario = prov.get("project") or {}, prov.get("scenario") or {}
    software, host = prov.get("software") or {}, prov.get("host") or {}
    durations = prov.get("durations") or {}
    libraries = ", ".join(f"{k} {v}" for k, v in (software.get("libraries") or {}).items())
    pairs = [("project", f"rover-bench {project.get('version')} commit {project.get('commit')} "
                         f"({project.get('tree')})"),
             ("scenario file", scenario.get("source")), ("overrides", scenario.get("overrides") or "none"),
             ("resolved scenario sha256", scenario.get("sha256")), ("seed", prov.get("seed")),
             ("derived seeds", prov.get("seeds")),
             ("python", f"{software.get('python')} {software.get('implementation', '')} on "
                        f"{software.get('platform')}"),
             ("libraries", libraries), ("host", f"{host.get('cpu_count')} cores, load "
                                                f"{host.get('loadavg_1_5_15')} at {host.get('started_utc')}"),
             ("durations", ", ".join(f"{k} {number(v)} s" for k, v in durations.items()))]
    out = ["<h2>Provenance</h2>", html.key_values(pairs)]
    if scenario.get("toml"):
        out.append(html.preformatted(str(scenario["toml"]), "The resolved scenario (rover-bench run on it "
                                                            "repeats the run)"))
    return out


def _files_section(folder: Path) -> list[str]:
    links = [f'<a href="{html.text(name)}">{html.text(name)}</a>' for name in RUN_FILES
             if (folder / name).is_file()]
    return [f'<p class="muted">Files of the run: {", ".join(links) or "none"}.</p>']


def build_report(data: RunData, traceback: str = "", made: Sequence[Made] | None = None) -> str:
    """The page's HTML text."""
    result = data.result
    made = make_figures(data) if made is None else made
    verdict = verdict_of(result)
    name = str(result.get("scenario", data.folder.name))
    criteria = result.get("criteria") or []
    failed = [shown(c) for c in criteria if not c.get("passed")]
    summary = {"pass": f"every criterion passed ({len(criteria)})",
               "fail": f"{len(failed)} of {len(criteria)} criteria failed: "
                       + "; ".join(f"{s.metric} measured {s.measured}, limit {s.limit}, {s.miss}"
                                   for s in failed),
               "error": f"the run could not run: {str(result.get('error') or '').splitlines()[0][:300]}"
               if result.get("error") else "the run could not run"}[verdict]
    head = [f"<h1>{html.text(name)} {html.badge(verdict)}</h1>",
            f'<p class="muted">{html.text(data.folder.name)}: mode {html.text(result.get("mode"))}, seed '
            f'{html.text(result.get("seed"))}, {number(result.get("duration_wall_s"))} s wall</p>',
            f'<div class="verdict {verdict}">{html.badge(verdict)} {html.text(summary)}</div>']
    body = [*head, *_error_section(result, traceback), *_criteria_section(result, made),
            *_paper_section(data), *_figures_section(made), *_metrics_section(data.metrics),
            *_provenance_section(result), *_files_section(data.folder)]
    return html.page(f"{name}: {verdict.upper()}", body)


def sidecar(data: RunData, made: Sequence[Made]) -> dict[str, Any]:
    """report.json: the verdict, each figure (thumbnail or reason), the figure of each criterion."""
    available = [m.name for m in made if m.png]
    return {"verdict": verdict_of(data.result), "report": REPORT_FILE,
            "figures": [{"name": m.name, "title": m.title, "made": bool(m.png), "applies": m.applies,
                         "reason": m.reason, "seconds": round(m.seconds, 3),
                         "thumbnail": html.png_uri(m.thumb) if m.thumb else None} for m in made],
            "criteria_figures": {str(c.get("metric")): figure_for(str(c.get("metric")), available)
                                 for c in data.result.get("criteria") or []}}


def write_atomic(path: Path, text_: str) -> None:
    """Write a text file whole or not at all (its temporary file removed when the write fails)."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text_, encoding="utf-8")
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_report(folder: Path, *, result: Mapping[str, Any] | None = None, traceback: str = "") -> Path:
    """Write ``folder/report.html`` (and report.json) from what the folder holds; returns its path."""
    folder = Path(folder)
    data = RunData(folder, result)
    made = make_figures(data)
    path = folder / REPORT_FILE
    write_atomic(path, build_report(data, traceback, made))
    write_atomic(folder / REPORT_INDEX, json.dumps(sidecar(data, made), indent=1) + "\n")
    return path


def write_report_safely(folder: Path, *, result: Mapping[str, Any] | None = None,
                        traceback: str = "") -> Path | None:
    """``write_report``, never raising: a report that fails is said on stderr (the run's verdict stands)."""
    try:
        return write_report(folder, result=result, traceback=traceback)
    except Exception as exc:
        print(f"rover-bench: warning: report.html not written for {folder}: {type(exc).__name__}: {exc}",
              file=sys.stderr)
        if not isinstance(exc, OSError):  # a full disk, a folder gone: said; anything else is a bug
            tb.print_exc(file=sys.stderr)
        return None
