"""``index.html`` of a campaign: its verdict counts and pass rate, its parameters and criteria, the summary
per parameter value, every error row with its error and traceback, per swept parameter a figure of the
pass rate and of each key metric (the criteria's) against that parameter (median and 5-95 % over the
runs at each value, every run a dot), every run's row, and the provenance from campaign.json.

Made from the campaign folder alone (results.parquet, campaign.json): ``python -m
scenarios.report.campaign_index DIR`` rewrites it. One self-contained page, as a run's report.
"""

from __future__ import annotations

import io
import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from scenarios.campaigns.store import RESULTS
from scenarios.campaigns.summary import grouping, metric_columns, summarise
from scenarios.report import html
from scenarios.report.campaign_record import read_record
from scenarios.report.criteria import limit_of, number, unit_of
from scenarios.report.figures import new_figure
from scenarios.report.run_report import write_atomic

INDEX_FILE = "index.html"
BINS = 5
"""Bins of a random parameter that is a number (as the summary's)."""
MAX_ROWS = 5000
"""Runs listed in the page's table of runs at most (every error row is listed in its own section)."""
MAX_TRACEBACKS = 200
"""Error rows shown with their traceback at most (the others with their error text)."""
MAX_PLOTTED_METRICS = 8
"""Key metrics drawn per parameter at most."""
COLORS = {"pass": "#2e7d32", "fail": "#c62828", "error": "#6a1b9a"}
FILES = (RESULTS, "summary.csv", "summary.parquet", "plan.json", "campaign.json", "cluster.json")


@dataclass(frozen=True)
class CampaignData:
    """What a campaign folder holds: its table of runs, its record, its axes, criteria and key metrics."""

    folder: Path
    table: pd.DataFrame
    record: dict[str, Any]
    axes: list[str]
    random_axes: list[str]
    criteria: list[dict[str, Any]]
    metrics: list[str]

    @property
    def campaign(self) -> dict[str, Any]:
        """The campaign as its file declared it (campaign.json; {} without one)."""
        return self.record.get("campaign") or {}

    def statuses(self, rows: pd.DataFrame | None = None) -> dict[str, int]:
        """Runs by status (pass, fail, error)."""
        status = (self.table if rows is None else rows)["status"].astype(str)
        return {s: int((status == s).sum()) for s in ("pass", "fail", "error")}


def _axes_of_table(table: pd.DataFrame) -> list[str]:
    """The columns between the seed and the key: the axes (the store writes them there)."""
    cols = list(table.columns)
    if "seed" not in cols or "key" not in cols:
        return []
    return cols[cols.index("seed") + 1: cols.index("key")]


def key_metrics(table: pd.DataFrame, axes: list[str]) -> list[str]:
    """The metrics the criteria judge (``ok.METRIC`` columns) that are numbers; else the first metrics."""
    numeric = metric_columns(table, axes)
    judged = []
    for c in table.columns:
        if c.startswith("ok."):
            name = re.sub(r"\.\d+$", "", c[3:]) if c[3:] not in numeric else c[3:]
            if name in numeric and name not in judged:
                judged.append(name)
    return judged or [m for m in numeric if m != "status"][:4]


def load(folder: Path) -> CampaignData:
    """Read a campaign folder (results.parquet is required)."""
    folder = Path(folder)
    table = pd.read_parquet(folder / RESULTS)
    record = read_record(folder)
    declared = record.get("campaign") or {}
    axes = [a for a in declared.get("axes") or _axes_of_table(table) if a in table.columns]
    random_axes = [a for a in declared.get("random_axes") or [] if a in axes]
    if table.empty:
        table = pd.DataFrame(columns=["run", "seed", *axes, "key", "status", "passed"])
    criteria = [dict(c) for c in declared.get("criteria") or [] if isinstance(c, Mapping)]
    return CampaignData(folder, table, record, axes, random_axes, criteria, key_metrics(table, axes))


def verdict_of(data: CampaignData) -> str:
    """error (a run raised), fail (below require_pass_rate), pass (met it) or done (none was required)."""
    counts = data.statuses()
    required = data.campaign.get("require_pass_rate")
    runs = len(data.table)
    if counts["error"]:
        return "error"
    if required is None:
        return "done"
    return "pass" if runs and counts["pass"] / runs >= float(required) else "fail"


def _badge(verdict: str) -> str:
    return html.badge(verdict) if verdict != "done" else '<span class="badge notrun">DONE</span>'


def _percent(x: Any) -> str:
    try:
        return f"{100 * float(x):.0f} %" if math.isfinite(float(x)) else "-"
    except (TypeError, ValueError):
        return "-"


# -- the ordering of an axis's values ---------------------------------------------------------------------

def _sort_key(value: str) -> float | None:
    try:
        return float(value)
    except ValueError:
        found = re.match(r"^[(\[]\s*(-?[0-9.eE+-]+)\s*,", value)  # a bin: "(0.996, 2.0]"
        return float(found.group(1)) if found else None


def ordered(values: Sequence[str]) -> list[str]:
    """An axis's values: by number when they all are numbers (or bins), else in the campaign's order."""
    keys = [_sort_key(v) for v in values]
    numbers = [k for k in keys if k is not None]
    if values and len(numbers) == len(values):
        return [v for _, v in sorted(zip(numbers, values, strict=True), key=lambda kv: kv[0])]
    return list(values)


def groups(data: CampaignData, axis: str) -> tuple[pd.Series, list[str]]:
    """Each run's value of an axis as text (a random number binned) and the values in order."""
    keys = grouping(data.table, axis, axis in data.random_axes, BINS)
    return keys, ordered([str(v) for v in pd.unique(keys)])


# -- figures ----------------------------------------------------------------------------------------------

def _limits(data: CampaignData, metric: str) -> list[tuple[str, Any]]:
    return [(str(c.get("op")), c.get("value")) for c in data.criteria if c.get("metric") == metric]


def _pass_panel(ax: Any, data: CampaignData, keys: pd.Series, values: list[str]) -> None:
    x = np.arange(len(values))
    bottom = np.zeros(len(values))
    for status in ("pass", "fail", "error"):
        share = np.array([data.statuses(data.table[keys == v])[status] / max(1, int((keys == v).sum()))
                          for v in values])
        ax.bar(x, share, bottom=bottom, color=COLORS[status], label=status, width=0.7)
        bottom += share
    for i, v in enumerate(values):
        ax.text(i, 1.01, f"{int((keys == v).sum())} runs", ha="center", va="bottom", fontsize=7)
    required = data.campaign.get("require_pass_rate")
    if required is not None:
        ax.axhline(float(required), color="black", ls="--", lw=1, label="required")
    ax.set_ylim(0, 1.35)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_title("share of runs that passed, failed, raised", fontsize=9)
    ax.legend(fontsize=7, loc="upper center", ncols=4, frameon=False)


def _metric_panel(ax: Any, data: CampaignData, keys: pd.Series, values: list[str], metric: str) -> None:
    rng = np.random.default_rng(0)  # the dots' jitter: the same page every time
    ran = data.table["status"].astype(str) != "error"
    column = pd.to_numeric(data.table[metric], errors="coerce")
    medians, left_out = [], 0
    for i, v in enumerate(values):
        y = column[(keys == v) & ran].to_numpy(dtype=float)
        left_out += int(np.sum(~np.isfinite(y) & ~np.isnan(y)))
        y = y[np.isfinite(y)]
        if not y.size:
            medians.append(np.nan)
            ax.text(i, 0.5, "no value", transform=ax.get_xaxis_transform(), ha="center", fontsize=7,
                    color="#6a1b9a")
            continue
        ax.plot(i + rng.uniform(-0.15, 0.15, y.size), y, ".", color="tab:blue", alpha=0.35, ms=4)
        lo, mid, hi = np.percentile(y, (5, 50, 95))
        ax.errorbar([i], [mid], yerr=[[mid - lo], [hi - mid]], fmt="o", color="black", capsize=4, ms=5)
        medians.append(mid)
    ax.plot(np.arange(len(values)), medians, "-", color="black", lw=1)
    for _, value in _limits(data, metric):
        for lim in value if isinstance(value, list | tuple) else [value]:
            if isinstance(lim, int | float) and not isinstance(lim, bool):
                ax.axhline(float(lim), color="tab:red", ls="--", lw=1)
    unit = unit_of(metric)
    said = f"; {left_out} not finite (left out)" if left_out else ""
    ax.set_title(f"{metric}{f' ({unit})' if unit else ''}{said}", fontsize=9)


def parameter_figure(data: CampaignData, axis: str) -> Any:
    """Pass rates and every key metric against one parameter (median and 5-95 % over its runs, each a dot;
    the criteria's limits dashed red)."""
    keys, values = groups(data, axis)
    metrics = data.metrics[:MAX_PLOTTED_METRICS]
    cols = 2 if metrics else 1
    rows = math.ceil((1 + len(metrics)) / cols)
    fig, axes = new_figure(rows, 2.9, cols=cols, left_in=0.7)
    fig.subplots_adjust(wspace=0.25, hspace=0.75 / rows + 0.35)
    panels = list(axes.flat)
    _pass_panel(panels[0], data, keys, values)
    for ax, metric in zip(panels[1:], metrics, strict=False):
        _metric_panel(ax, data, keys, values, metric)
    for ax in panels[1 + len(metrics):]:
        ax.set_visible(False)
    ticks = [v if len(v) <= 16 else v[:15] + "..." for v in values]
    for ax in panels[: 1 + len(metrics)]:
        ax.set_xticks(np.arange(len(values)), ticks, fontsize=7, rotation=30 if len(values) > 6 else 0)
        ax.set_xlim(-0.6, len(values) - 0.4)
        ax.set_xlabel(axis, fontsize=8, labelpad=1)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(axis="y", alpha=0.3)
    return fig


def figure_png(fig: Any) -> bytes:
    """A figure as PNG bytes."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=fig.dpi)
    return buffer.getvalue()


def _figures_section(data: CampaignData) -> list[str]:
    out = ["<h2>Per parameter: pass rate and the key metrics</h2>"]
    if not data.axes:
        return [*out, '<p class="muted">The campaign sweeps no parameter but the seed.</p>']
    if data.table.empty:
        return [*out, html.unavailable("the campaign has no stored run")]
    for axis in data.axes:
        title = f"Against {axis}"
        out.append(f'<section id="param-{html.text(axis)}"><h3>{html.text(title)}</h3>')
        try:
            out.append(html.image(html.png_uri(figure_png(parameter_figure(data, axis))), title))
        except Exception as exc:  # a figure that breaks says so; the page still comes out
            out.append(html.unavailable(f"the figure failed: {type(exc).__name__}: {exc}"))
        binned = " (binned in equal-width bins: a random parameter)" if axis in data.random_axes else ""
        out.append(f'<p class="caption">Top left: the share of the runs at each value of {html.text(axis)}'
                   f"{binned} that passed every criterion, failed one, or raised. Then each key metric: "
                   "every run that ran is a dot (other parameters and seeds spread them), black the median "
                   "with the 5-95 % range, red dashed the criterion's limit.</p></section>")
    return out


# -- tables -----------------------------------------------------------------------------------------------

def _metric_cell(row: Mapping[Any, Any], metric: str) -> str:
    rate = row.get(f"pass_rate.{metric}")
    judged = f"<b>{_percent(rate)}</b> pass<br>" if rate is not None and not pd.isna(rate) else ""
    unit = unit_of(metric)
    spread = (f"{html.text(number(row.get(f'{metric}.p50')))} [{html.text(number(row.get(f'{metric}.p5')))}, "
              f"{html.text(number(row.get(f'{metric}.p95')))}]{' ' + unit if unit else ''}")
    finite = row.get(f"{metric}.finite")
    runs = row.get("runs", 0) - row.get("errors", 0)
    if finite is not None and not pd.isna(finite) and int(finite) == 0:
        return judged + '<span class="muted">no value (no run measured it)</span>'
    note = (f'<br><span class="muted">{int(finite)} of {int(runs)} finite</span>'
            if finite is not None and not pd.isna(finite) and int(finite) < runs else "")
    return judged + spread + note


def _summary_rows(data: CampaignData, summary: pd.DataFrame) -> list[Mapping[Any, Any]]:
    """The summary's rows: all runs, then each parameter's values in order, then the combinations."""
    by = {(str(r["parameter"]), str(r["value"])): r for r in summary.to_dict("records")}
    out = [by[("all", "all")]] if ("all", "all") in by else []
    for axis in data.axes:
        _, values = groups(data, axis)
        out += [by[(axis, v)] for v in values if (axis, v) in by]
    return out + [r for r in summary.to_dict("records") if r["parameter"] == "combination"]


def summary_section(data: CampaignData) -> list[str]:
    """The summary per parameter value: runs, pass, fail, error, pass rate, each key metric's spread."""
    summary = summarise(data.table, data.axes, tuple(data.random_axes), BINS)
    head = ["parameter", "value", "runs", "pass", "fail", "error", "pass rate",
            *[f"{m}: pass, median [p5, p95]" for m in data.metrics]]
    rows, classes = [], []
    for r in _summary_rows(data, summary):
        runs, errors = int(r["runs"]), int(r["errors"])
        passed = round(float(r["pass_rate"]) * runs)
        rows.append([html.text(r["parameter"]), html.text(r["value"]), str(runs), str(passed),
                     str(runs - passed - errors), str(errors), _percent(r["pass_rate"]),
                     *[_metric_cell(r, m) for m in data.metrics]])
        classes.append("errored" if errors else "")
    return ["<h2>Summary per parameter value</h2>",
            html.table(head, rows, classes, numeric=(2, 3, 4, 5, 6)),
            '<p class="muted">An error row counts as not passed. The same table is in summary.csv.</p>']


def _labels(row: Mapping[Any, Any], axes: Sequence[str]) -> str:
    return ", ".join(f"{a}={row.get(a)}" for a in axes)


def errors_section(data: CampaignData) -> list[str]:
    """Every error row: its run, seed, parameters and key, its error, and its traceback folded under it."""
    rows = data.table[data.table["status"].astype(str) == "error"].to_dict("records")
    if not rows:
        return ["<h2>Errors</h2>", '<p class="muted">No run raised.</p>']
    cells, below = [], []
    for i, r in enumerate(rows):
        cells.append([html.text(r.get("run")), html.text(r.get("seed")), html.text(_labels(r, data.axes)),
                      f"<code>{html.text(r.get('key'))}</code>", html.badge("error"),
                      f"<b>{html.text(r.get('error') or 'no error text')}</b>"])
        trace = str(r.get("traceback") or "")
        below.append(html.preformatted(trace, f"Traceback of run {r.get('run')}")
                     if trace and i < MAX_TRACEBACKS else "")
    more = (f'<p class="muted">Tracebacks of the first {MAX_TRACEBACKS} shown; every one is in '
            f"{RESULTS} (column traceback).</p>" if len(rows) > MAX_TRACEBACKS else "")
    return [f"<h2>Errors: {len(rows)} of {len(data.table)} runs could not run</h2>",
            html.table(["run", "seed", "parameters", "key", "status", "error"], cells,
                       ["errored"] * len(rows), numeric=(0, 1), below=below), more]


def _failed_criteria(row: Mapping[Any, Any]) -> str:
    return ", ".join(str(k)[3:] for k, v in row.items() if str(k).startswith("ok.") and v is False)


def runs_section(data: CampaignData) -> list[str]:
    """Every run's row (up to MAX_ROWS): its seed, parameters, verdict, failed criteria, key metrics."""
    table = data.table
    head = ["run", "seed", *data.axes, "verdict", "failed criteria",
            *[m + (f" ({unit_of(m)})" if unit_of(m) else "") for m in data.metrics], "wall (s)", "key"]
    rows, classes = [], []
    for r in table.head(MAX_ROWS).to_dict("records"):
        status = str(r.get("status"))
        failed = ("raised: " + str(r.get("error") or "")[:200]) if status == "error" else _failed_criteria(r)
        rows.append([html.text(r.get("run")), html.text(r.get("seed")),
                     *[html.text(r.get(a)) for a in data.axes], html.badge(status), html.text(failed),
                     *[html.text(number(r.get(m))) for m in data.metrics],
                     html.text(number(r.get("wall_s"), 3)),
                     f"<code>{html.text(r.get('key'))}</code>"])
        classes.append({"fail": "failed", "error": "errored"}.get(status, ""))
    more = (f'<p class="muted">The first {MAX_ROWS} of {len(table)} runs; every one is in {RESULTS}.</p>'
            if len(table) > MAX_ROWS else "")
    return [f"<h2>Runs ({len(table)})</h2>",
            html.table(head, rows, classes, numeric=(0, 1)), more]


# -- the campaign, its parameters, its provenance ---------------------------------------------------------

def parameters_section(data: CampaignData) -> list[str]:
    """The swept parameters with their values, the fixed settings, the seeds and the criteria."""
    camp = data.campaign
    rows = []
    for axis in data.axes:
        kind = "random" if axis in data.random_axes else "grid"
        declared = (camp.get(kind) or {}).get(axis)
        _, values = groups(data, axis)
        shown = declared if declared is not None else values
        said = ", ".join(map(str, shown)) if isinstance(shown, list) else str(shown)
        rows.append([f"<code>{html.text(axis)}</code>", kind, html.text(said)])
    seeds = camp.get("seeds") or sorted(pd.unique(data.table["seed"]).tolist())
    rows.append(["<code>seed</code>", "seeds", html.text(_short_list(seeds))])
    for key, value in (camp.get("fixed") or {}).items():
        rows.append([f"<code>{html.text(key)}</code>", "set", html.text(value)])
    crit = [[f"<code>{html.text(c.get('metric'))}</code>",
             html.text(limit_of(str(c.get("op")), c.get("value"), unit_of(str(c.get("metric"))))),
             html.text(c.get("text") or "")] for c in data.criteria]
    out = ["<h2>Parameters</h2>", html.table(["parameter", "kind", "values"], rows)]
    if crit:
        out += ["<h3>Criteria (each run is judged by all)</h3>",
                html.table(["metric", "limit", "criterion"], crit)]
    return out


def _short_list(values: Sequence[Any], shown: int = 12) -> str:
    values = list(values)
    if len(values) <= shown:
        return ", ".join(map(str, values))
    return ", ".join(map(str, values[:shown])) + f", ... ({len(values)} seeds)"


def provenance_section(data: CampaignData) -> list[str]:
    """The campaign file with its sha256, and each session that ran it: project, software, host, cluster."""
    out = ["<h2>Provenance</h2>"]
    if not data.record:
        return [*out, '<p class="muted">The campaign folder has no campaign.json (made before it was '
                      "written, or by another tool): the project and host that ran it are not known.</p>"]
    file = data.campaign.get("file") or {}
    out.append(html.key_values([("campaign file", file.get("path")),
                                ("its sha256", file.get("sha256") or file.get("error")),
                                ("base scenario", data.campaign.get("scenario")),
                                ("measure", data.campaign.get("measure"))]))
    if file.get("text"):
        out.append(html.preformatted(str(file["text"]), "The campaign file (rover-bench campaign on it "
                                                          "repeats the campaign)"))
    rows = []
    for s in data.record.get("sessions") or []:
        project, host, soft = s.get("project") or {}, s.get("host") or {}, s.get("software") or {}
        rows.append([html.text(host.get("started_utc")),
                     html.text(f"rover-bench {project.get('version')} commit {project.get('commit')} "
                               f"({project.get('tree')})"),
                     html.text(f"Python {soft.get('python')}; "
                               + ", ".join(f"{k} {v}" for k, v in (soft.get("libraries") or {}).items())),
                     html.text(f"{host.get('cpu_count')} cores, load {host.get('loadavg_1_5_15')}"),
                     html.text(", ".join(f"{k} {v}" for k, v in (s.get("cluster") or {}).items())),
                     html.text(f"{s.get('ran')} run, {s.get('stored_before')} stored before, of "
                               f"{s.get('planned')}" + (f"; only {s['only']}" if s.get("only") else "")),
                     html.text(number(s.get("wall_s"), 4))])
    out += ["<h3>Sessions (each call of rover-bench campaign)</h3>",
            html.table(["started (UTC)", "project", "software", "host", "cluster", "runs", "wall (s)"], rows,
                       numeric=(6,))]
    return out


def _files_section(folder: Path) -> list[str]:
    links = [f'<a href="{html.text(n)}">{html.text(n)}</a>' for n in FILES if (folder / n).is_file()]
    return [f'<p class="muted">Files of the campaign: {", ".join(links) or "none"}.</p>']


def _headline(data: CampaignData, verdict: str) -> str:
    counts, runs = data.statuses(), len(data.table)
    required = data.campaign.get("require_pass_rate")
    rate = counts["pass"] / runs if runs else float("nan")
    said = (f"{runs} runs: {counts['pass']} passed, {counts['fail']} failed, {counts['error']} could not "
            f"run; pass rate {_percent(rate)}"
            + (f" (required {_percent(required)})" if required is not None else ""))
    if counts["error"]:
        errors = data.table[data.table["status"].astype(str) == "error"]
        first = "; ".join(sorted({str(e).splitlines()[0][:200] for e in errors["error"].fillna("")})[:3])
        said += f". Errors: {first}"
    return f'<div class="verdict {html.text(verdict if verdict != "done" else "pass")}">{_badge(verdict)} ' \
           f"{html.text(said)}</div>"


def build_campaign_index(data: CampaignData) -> str:
    """The campaign's page."""
    name = data.campaign.get("name") or data.folder.name
    verdict = verdict_of(data)
    wall = pd.to_numeric(data.table.get("wall_s", pd.Series(dtype=float)), errors="coerce").sum()
    workers = data.table["worker"].nunique() if "worker" in data.table else 0
    body = [f"<h1>Campaign {html.text(name)} {_badge(verdict)}</h1>",
            f'<p class="muted">{html.text(data.campaign.get("description") or "")}</p>',
            _headline(data, verdict),
            html.key_values([("base scenario", data.campaign.get("scenario", "not recorded")),
                             ("swept", ", ".join(data.axes) or "the seed only"),
                             ("key metrics", ", ".join(data.metrics) or "none"),
                             ("runs' own time", f"{number(wall, 4)} s on {workers} worker(s)")]),
            *summary_section(data), *errors_section(data), *_figures_section(data), *parameters_section(data),
            *runs_section(data), *provenance_section(data), *_files_section(data.folder)]
    return html.page(f"campaign {name}: {verdict.upper()}", body)


def write_campaign_index(folder: Path) -> Path:
    """``folder/index.html`` from the campaign's table and record; returns its path."""
    folder = Path(folder)
    path = folder / INDEX_FILE
    write_atomic(path, build_campaign_index(load(folder)))
    return path


def write_campaign_index_safely(folder: Path) -> Path | None:
    """``write_campaign_index``, never raising (the campaign's table and exit code stand without it)."""
    try:
        return write_campaign_index(folder)
    except Exception as exc:
        print(f"rover-bench: warning: index.html not written in {folder}: {type(exc).__name__}: {exc}",
              file=sys.stderr)
        return None


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m scenarios.report.campaign_index DIR``: rewrite DIR/index.html from its table."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m scenarios.report.campaign_index CAMPAIGN_DIR", file=sys.stderr)
        return 2
    folder = Path(args[0])
    if not (folder / RESULTS).is_file():
        print(f"error: {folder / RESULTS}: no such file (not a campaign folder?)", file=sys.stderr)
        return 2
    print(write_campaign_index(folder))
    return 0


if __name__ == "__main__":
    sys.exit(main())
