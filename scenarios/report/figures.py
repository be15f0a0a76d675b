"""The report's figures, drawn with matplotlib (its Agg renderer: no display, no pyplot state), each only
from what the run folder holds: a figure whose data is missing raises ``Unavailable`` with the reason the
page shows in its place; one that does not apply to the run (no faults scheduled, no slip estimated)
raises ``NotApplicable`` and is left out.

Each figure names the metrics it shows, so that a failed criterion points at the figure to look at.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from scenarios.report.criteria import number, unit_of
from scenarios.report.data import RECONSTRUCTION_FILE, RunData

WIDTH_IN, DPI = 10.0, 100
"""Figure width (inches) and resolution of the page's images (dots per inch)."""
MAP_CELL_M = 0.03
"""Cell of the height maps (m)."""
COLORS = {"truth": "black", "compensated": "tab:blue", "uncompensated": "tab:red", "reference": "tab:green",
          "paper": "tab:gray", "emitted": "black", "used": "tab:green", "rejected": "tab:orange",
          "lost": "tab:red"}
LEVEL_COLORS = {1: "gold", 2: "darkorange", 3: "red"}


class Unavailable(Exception):
    """The figure cannot be made from what the run holds (the message says why)."""


class NotApplicable(Exception):
    """The figure does not apply to this run (e.g. no faults were scheduled)."""


@dataclass(frozen=True)
class FigureSpec:
    """One figure of the report: its anchor name, title, caption, what it draws and the metrics it shows."""

    name: str
    title: str
    caption: str
    draw: Callable[[RunData], Figure]
    shows: Callable[[str], bool]


def new_figure(rows: int = 1, height_in: float = 4.0, cols: int = 1, left_in: float = 0.8,
               right_in: float = 0.25, **kwargs: Any) -> tuple[Figure, Any]:
    """A figure of ``rows`` x ``cols`` axes with fixed margins (inches; a layout engine costs seconds)."""
    height = height_in * rows
    fig = Figure(figsize=(WIDTH_IN, height), dpi=DPI)
    fig.subplots_adjust(left=left_in / WIDTH_IN, right=1 - right_in / WIDTH_IN, bottom=0.6 / height,
                        top=1 - 0.35 / height, hspace=0.35 * 2 / height_in, wspace=0.15)
    axes = fig.subplots(rows, cols, squeeze=False, **kwargs)
    return fig, axes


def _shade_phases(ax: Any, data: RunData) -> None:
    for name, (lo, hi) in data.phases().items():
        if name == "moving":
            ax.axvspan(lo, hi, color="tab:blue", alpha=0.06, lw=0)


# -- height maps (the paper's Figure 7) -------------------------------------------------------------------

def _region() -> Any:
    from estimator.geometry.region import PAPER_REGION

    return PAPER_REGION


def height_grid(points: np.ndarray, region: Any, cell_m: float = MAP_CELL_M) -> np.ndarray:
    """Mean Z (mm) of the points in each cell of the region (NaN where none fell), rows along Y."""
    return height_grid_blocks([points], region, cell_m)[0]


def height_grid_blocks(blocks: Iterable[np.ndarray], region: Any,
                       cell_m: float = MAP_CELL_M) -> tuple[np.ndarray, int]:
    """``height_grid`` of the points given as blocks of rows (a long run's scan is never all in memory),
    and how many points there were."""
    nx = max(1, round((region.x_max - region.x_min) / cell_m))
    ny = max(1, round((region.y_max - region.y_min) / cell_m))
    total, count, n = np.zeros(nx * ny), np.zeros(nx * ny, dtype=np.int64), 0
    for block in blocks:
        points = np.asarray(block, dtype=float).reshape(-1, 3)
        n += len(points)
        points = points[np.isfinite(points).all(axis=1)]
        ix = np.floor((points[:, 0] - region.x_min) / cell_m).astype(int)
        iy = np.floor((points[:, 1] - region.y_min) / cell_m).astype(int)
        keep = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        flat = iy[keep] * nx + ix[keep]
        total += np.bincount(flat, weights=points[keep, 2], minlength=nx * ny)
        count += np.bincount(flat, minlength=nx * ny)
    with np.errstate(invalid="ignore", divide="ignore"):
        grid = np.where(count > 0, total / np.maximum(count, 1), np.nan) * 1e3
    return fill_holes(grid.reshape(ny, nx)), n


def fill_holes(grid: np.ndarray, min_neighbours: int = 4) -> np.ndarray:
    """Empty cells with at least ``min_neighbours`` filled ones of their 8 take their mean (one pass: the
    gaps between far scan lines close, the shadows behind rocks stay empty)."""
    padded = np.pad(grid, 1, constant_values=np.nan)
    stack = np.stack([padded[1 + dy:padded.shape[0] - 1 + dy, 1 + dx:padded.shape[1] - 1 + dx]
                      for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx])
    count = np.isfinite(stack).sum(axis=0)
    with np.errstate(invalid="ignore"):
        mean = np.nansum(stack, axis=0) / np.maximum(count, 1)
    fill = ~np.isfinite(grid) & (count >= min_neighbours)
    return np.where(fill, mean, grid)


def truth_points(data: RunData) -> Callable[[], Iterator[np.ndarray]] | None:
    """The LRF's true hit points of every line in the start-level frame (as the judge compares them), as
    blocks of rows read on each pass (an hour's truth is never all in memory); None without them."""
    lrf, rover = data.truth_channel("lrf"), data.truth_channel("rover")
    if lrf is None or rover is None or "hit_points_world" not in lrf or not len(rover.get("t", ())):
        return None
    from scenarios.judging.judge import start_level_from_world

    rot, origin = start_level_from_world(rover)

    def blocks() -> Iterator[np.ndarray]:
        for block in lrf.rows("hit_points_world"):
            points = np.asarray(block, dtype=float).reshape(-1, 3)
            points = points[np.isfinite(points).all(axis=1)]
            yield np.asarray((points - origin) @ rot.T)
    return blocks


def draw_height_maps(data: RunData) -> Figure:
    """Truth, standing reference, moving scan without and with attitude compensation: mean Z per cell."""
    found = data.scan_points()
    if found is None:
        raise Unavailable(data.missing.get("arrays", "no reconstruction") + ", and no onboard reconstruction")
    scans, source = found
    panels = [("true surface (the LRF's true hits)", truth_points(data)),
              ("standing reference scan", scans["reference"]),
              ("moving scan, without attitude compensation", scans["uncompensated"]),
              ("moving scan, with attitude compensation", scans["compensated"])]
    region = _region()
    grids = []
    for title, blocks in panels:
        grid, n = (None, 0) if blocks is None else height_grid_blocks(blocks(), region)
        grids.append((title, grid if n else None))
    if all(g is None for _, g in grids[1:]):
        raise Unavailable("the run's reconstruction holds no points (no line was processed)")
    scale = next((g for _, g in grids if g is not None and np.isfinite(g).any()), None)
    assert scale is not None
    vmin, vmax = np.nanpercentile(scale, [2, 98])
    fig, axes = new_figure(2, 3.6, cols=2, right_in=1.4, sharex=True, sharey=True)
    extent = (region.x_min, region.x_max, region.y_min, region.y_max)
    image = None
    for ax, (title, grid) in zip(axes.flat, grids, strict=True):
        ax.set_title(title, fontsize=10, y=1.0)  # a fixed place: no measuring of the tick labels
        ax.set_aspect("equal")
        if grid is None:
            reason = data.missing.get("truth", "no points") if title.startswith("true") else "no points"
            ax.text(0.5, 0.5, f"not available:\n{reason}", ha="center", va="center", transform=ax.transAxes)
            continue
        image = ax.imshow(grid, origin="lower", extent=extent, vmin=vmin, vmax=vmax, cmap="viridis",
                          interpolation="nearest")
    for ax in axes[1]:
        ax.set_xlabel("X (m, right)")
    for ax in axes[:, 0]:
        ax.set_ylabel("Y (m, forward)")
    if source != RECONSTRUCTION_FILE:
        fig.suptitle(f"from {source} (the run was not judged)", fontsize=9)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.8, fraction=0.05, pad=0.02,
                     label=f"mean Z per {MAP_CELL_M * 100:g} cm cell (mm)")
    return fig


# -- mesh error bars (the paper's Figure 9) ---------------------------------------------------------------

def draw_mesh_errors(data: RunData) -> Figure:
    """Mean |Z - Z'| against the standing mesh with its std, without and with compensation; the paper's."""
    m = data.metrics
    kinds = [k for k in ("uncompensated", "compensated") if f"{k}_mesh_error_mm" in m]
    if not kinds:
        reason = m.get("mesh_error") or "the run measured no mesh error (no moving scan on a standing mesh)"
        raise NotApplicable(str(reason))
    paper = _paper_mesh(str(data.result.get("scenario", "")))
    fig, axes = new_figure(1, 3.6)
    ax = axes[0, 0]
    x = np.arange(len(kinds))
    means = [_float(m.get(f"{k}_mesh_error_mm")) for k in kinds]
    stds = [_float(m.get(f"{k}_mesh_error_std_mm")) for k in kinds]
    width = 0.38 if paper else 0.6
    bars = ax.bar(x - (width / 2 if paper else 0), np.nan_to_num(means), width, yerr=np.nan_to_num(stds),
                  capsize=4, color=[COLORS[k] for k in kinds], label="this run (std as error bar)")
    for bar, value in zip(bars, means, strict=True):
        ax.annotate(f"{number(value, 3)} mm", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                    xytext=(0, 3), textcoords="offset points", ha="center", fontsize=9)
    if paper:
        values = [paper[f"{k}_mm"] for k in kinds]
        pbars = ax.bar(x + width / 2, values, width, color=COLORS["paper"], alpha=0.6,
                       label="the paper (Figure 9)")
        for bar, value in zip(pbars, values, strict=True):
            ax.annotate(f"about {value:g} mm", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                        xytext=(0, 3), textcoords="offset points", ha="center", fontsize=9)
    for c in data.result.get("criteria", []):
        judged = c.get("metric") in {f"{k}_mesh_error_mm" for k in kinds}
        if judged and not isinstance(c.get("threshold"), list):
            i = kinds.index(c["metric"].split("_mesh")[0])
            ax.hlines(float(c["threshold"]), i - 0.45, i + 0.45, colors="k", linestyles="--", lw=1)
            ax.annotate(f"limit {c['op']} {number(c['threshold'])} mm", (i + 0.45, float(c["threshold"])),
                        xytext=(2, 2), textcoords="offset points", fontsize=8)
    ax.set_xticks(x, [f"{k} (mean |Z - Z'|)" for k in kinds])
    ax.set_ylabel("mm")
    ax.legend(loc="upper right", fontsize=8)
    return fig


def _paper_mesh(scenario: str) -> dict[str, float] | None:
    from scenarios.report.paper import PAPER_RESULTS

    if scenario not in PAPER_RESULTS or scenario == "slip_ramp":
        return None
    from scenarios.reproduce.compensation.fig9 import EXPERIMENTS, PAPER

    experiment = next((e for e, name in EXPERIMENTS.items() if name == scenario), None)
    return None if experiment is None else dict(PAPER[experiment])


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


# -- travel and slip with the alarms (the paper's Figure 16) ----------------------------------------------

def alarm_changes(data: RunData) -> list[tuple[float, int, int]]:
    """The onboard's alarm level changes (device time s, level, previous level) from its telemetry."""
    telemetry = data.telemetry
    if telemetry is None:
        return []
    return sorted((t, int(v.get("level", 0)), int(v.get("previous_level", 0)))
                  for t, v in telemetry.packets.get("alarm_event", []))


def draw_slip(data: RunData) -> Figure:
    """Estimated travel and slip against the truth, the slip's 1-sigma band, the alarm levels' times."""
    arrays = data.arrays
    if data.scenario.get("estimator", {}).get("slip") is False:
        raise NotApplicable("the run estimated no slip ([estimator] slip = false)")
    if arrays is None:
        raise Unavailable(data.missing.get("arrays", "no reconstruction"))
    if "slip_t_s" not in arrays:
        raise NotApplicable("the run estimated no slip ([estimator] slip = false)")
    from estimator.protocols.telemetry import LEVEL_THRESHOLDS, LEVELS

    t = arrays["slip_t_s"]
    fig, axes = new_figure(2, 3.2, sharex=True)
    ax_t, ax_s = axes[0, 0], axes[1, 0]
    if "travel_y_m" in arrays and "travel_true_m" in arrays:
        valid = arrays.get("travel_valid", np.ones(len(t), bool)).astype(bool)
        ax_t.plot(t, arrays["travel_true_m"], color=COLORS["truth"], lw=1.5, label="true travel")
        ax_t.plot(t[valid], arrays["travel_y_m"][valid], ".", ms=2.5, color=COLORS["compensated"],
                  label="estimated travel (valid lines)")
        ax_t.set_ylabel("travel (m)")
        ax_t.legend(loc="upper left", fontsize=8)
    else:
        ax_t.text(0.5, 0.5, "the run kept no travel series", ha="center", transform=ax_t.transAxes)
    true, est = arrays["slip_true"], arrays.get("slip_filter")
    ax_s.plot(t, true, color=COLORS["truth"], lw=1.5, label="true slip")
    if "slip_eq4" in arrays:
        ax_s.plot(t, np.clip(arrays["slip_eq4"], -0.5, 1.5), color="0.75", lw=0.6, label="raw eq. 4")
    if "slip_spline" in arrays:
        ax_s.plot(t, arrays["slip_spline"], color="tab:purple", lw=1, ls="--", label="spline")
    if est is not None:
        sigma = arrays.get("slip_sigma", np.zeros_like(est))
        ax_s.fill_between(t, est - sigma, est + sigma, color=COLORS["compensated"], alpha=0.25, lw=0,
                          label="filter +-1 sigma")
        ax_s.plot(t, est, color=COLORS["compensated"], lw=1.2, label="filtered slip")
    for level, threshold in LEVEL_THRESHOLDS.items():
        ax_s.axhline(threshold, color=LEVEL_COLORS[level], lw=0.8, ls=":")
        crossed = np.flatnonzero(true >= threshold)
        if len(crossed):
            ax_s.axvline(t[crossed[0]], color=LEVEL_COLORS[level], lw=0.8, ls=":")
    for t_s, level, previous in alarm_changes(data):
        rise = level > previous
        shown = level if rise else previous
        ax_s.axvline(t_s, color=LEVEL_COLORS.get(shown, "k"), lw=1.6 if rise else 0.8,
                     ls="-" if rise else "--")
        ax_s.annotate(f"{LEVELS.get(shown, shown)} {'rises' if rise else 'clears'}", (t_s, 1.32),
                      rotation=90, fontsize=7, va="top", ha="right")
    ax_s.set_ylim(-0.3, 1.35)
    ax_s.set_ylabel("slip ratio")
    ax_s.set_xlabel("simulated time (s); dotted: the thresholds and when the true slip passes them; "
                    "solid: an alarm rises", fontsize=8)
    ax_s.legend(loc="upper left", fontsize=7, ncols=3)
    _note_delays(ax_s, data.metrics)
    return fig


def _note_delays(ax: Any, metrics: Mapping[str, Any]) -> None:
    parts = [f"{level} delay {number(metrics[f'{level}_delay_s'], 3)} s"
             for level in ("caution", "warning", "stuck") if f"{level}_delay_s" in metrics]
    if "slip_rmse" in metrics:
        parts.insert(0, f"slip RMSE {number(metrics['slip_rmse'], 3)}")
    if parts:
        ax.text(0.99, 0.04, ", ".join(parts), ha="right", va="bottom", fontsize=8, transform=ax.transAxes,
                bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})


# -- attitude and tilt ------------------------------------------------------------------------------------

def draw_attitude(data: RunData) -> Figure:
    """True and measured pitch and roll, the attitude the onboard used per line, and the LRF's tilt."""
    rover, att, lrf = data.truth_channel("rover"), data.truth_channel("attitude"), data.truth_channel("lrf")
    if rover is None and att is None:
        raise Unavailable(data.missing.get("truth", "no truth log"))
    fig, axes = new_figure(2, 3.0, sharex=True)
    ax, ax_tilt = axes[0, 0], axes[1, 0]
    if rover is not None:
        keep = thinned(len(rover["t"]))
        for name, color in (("pitch", "tab:blue"), ("roll", "tab:red")):
            ax.plot(rover["t"][keep], np.degrees(rover[name][keep]), color=color, lw=1.5,
                    label=f"true {name}")
    if att is not None:
        keep = thinned(len(att["t"]))
        for name, color in (("pitch", "tab:blue"), ("roll", "tab:red")):
            ax.plot(att["t"][keep], np.degrees(att[f"measured_{name}_rad"][keep]), color=color, lw=0.5,
                    alpha=0.5, label=f"measured {name} (sensor)")
    telemetry = data.telemetry
    if telemetry is not None and telemetry.packets.get("attitude"):
        for name, color in (("pitch", "tab:blue"), ("roll", "tab:red")):
            t, v = telemetry.series("attitude", f"{name}_rad")
            ax.plot(t, np.degrees(v), ".", ms=1.5, color=color, label=f"{name} the onboard used")
        t, tilt = telemetry.series("attitude", "tilt_rad")
        ax_tilt.plot(t, np.degrees(tilt), ".", ms=1.5, color="tab:green", label="tilt the onboard used")
    if lrf is not None and "tilt_deg" in lrf and len(lrf["t"]):
        centre = line_centres(lrf)
        keep = thinned(len(centre))
        ax_tilt.plot(lrf["t"][keep], centre[keep], color="k", lw=1, label="true tilt (centre of each line)")
    ax.set_ylabel("deg")
    ax.legend(loc="best", fontsize=7, ncols=3)
    ax_tilt.set_ylabel("LRF tilt (deg)")
    ax_tilt.set_xlabel("simulated time (s)")
    ax_tilt.legend(loc="best", fontsize=7)
    for a in (ax, ax_tilt):
        _shade_phases(a, data)
    return fig


PLOT_POINTS = 20_000
"""At most this many samples of a time series are drawn (every k-th: an hour of 50 Hz truth is 180,000)."""


def thinned(n: int, max_points: int = PLOT_POINTS) -> slice:
    """Every k-th of n samples, k the smallest that keeps at most max_points (all of a short run's)."""
    return slice(None, None, max(1, math.ceil(n / max_points)))


def line_centres(lrf: Any) -> np.ndarray:
    """The true tilt at the centre step of each line (deg), the lines' tilts read a block at a time."""
    shape, _ = lrf.head("tilt_deg")
    if len(shape) != 2:
        return np.asarray(lrf["tilt_deg"])
    return np.concatenate([np.asarray(b[:, shape[1] // 2], dtype=float) for b in lrf.rows("tilt_deg")]
                          or [np.empty(0)])


# -- lines per second -------------------------------------------------------------------------------------

def _rate(t: np.ndarray, cumulative: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Per-bin increase of a cumulative counter sampled at times t (the last sample at or before an edge)."""
    if not len(t):
        return np.zeros(len(edges) - 1)
    idx = np.searchsorted(t, edges, side="right") - 1
    at = np.where(idx >= 0, cumulative[np.clip(idx, 0, None)], 0.0)
    return np.diff(at) / np.diff(edges)


LINE_SERIES = {"device_health": (("lines_used", "used"), ("lines_rejected", "rejected")),
               "scan_lines": (("processed", "used"), ("rejected_outside_sweeps", "rejected"),
                              ("rejected_dropped", "rejected"), ("rejected_scanning_off", "rejected"))}
"""Cumulative line counters of the telemetry: device_health's line accounting where the recording has it,
else scan_lines' (used = processed); lost is scan_lines' in both."""


def line_rates(telemetry: Any, edges: np.ndarray) -> dict[str, np.ndarray]:
    """Lines per second used, rejected and lost in each bin, from the telemetry's cumulative counters."""
    kind = "device_health" if telemetry.packets.get("device_health") else "scan_lines"
    out: dict[str, np.ndarray] = {}
    for name, label in (*LINE_SERIES[kind], ("lost", "lost")):
        t, v = telemetry.series("scan_lines" if name == "lost" else kind, name)
        if len(t):
            out[label] = out.get(label, 0.0) + _rate(t, np.nan_to_num(v), edges)
    return out


def draw_lines(data: RunData) -> Figure:
    """Scan lines per second: emitted by the sensor, used, rejected and lost by the onboard."""
    telemetry = data.telemetry
    if telemetry is None or not any(telemetry.packets.get(k) for k in LINE_SERIES):
        return _line_totals(data)
    t_all = np.concatenate([telemetry.series(k, "t")[0] for k in LINE_SERIES if telemetry.packets.get(k)])
    edges = np.arange(0.0, math.floor(float(t_all.max())) + 1.0 + 1e-9, 1.0)
    if len(edges) < 2:
        raise Unavailable("the onboard's telemetry spans less than one second")
    fig, axes = new_figure(1, 3.4)
    ax = axes[0, 0]
    lrf = data.truth_channel("lrf")
    if lrf is not None and len(lrf.get("t", ())):
        counts, _ = np.histogram(lrf["t"], bins=edges)
        ax.step(edges[:-1], counts, where="post", color=COLORS["emitted"], lw=1, ls="--",
                label="emitted by the bench's LRF")
    rates = line_rates(telemetry, edges)
    if telemetry.packets.get("attitude"):  # one per processed line at its time: the exact count
        rates["used"] = np.histogram(telemetry.series("attitude", "t")[0], bins=edges)[0].astype(float)
    for label, rate in rates.items():
        ax.step(edges[:-1], rate, where="post", color=COLORS[label], lw=1.4, label=label)
    ax.set_ylabel("lines per second")
    ax.set_xlabel("device time (s): used, one attitude packet per processed line; rejected and lost, the "
                  "telemetry's cumulative counts (about 1 Hz)", fontsize=8)
    ax.legend(loc="upper right", fontsize=8)
    _shade_phases(ax, data)
    return fig


def _line_totals(data: RunData) -> Figure:
    """Without telemetry: the line accounting's totals from the onboard's summary or the metrics."""
    summary = data.onboard_summary or {}
    accounting = summary.get("line_accounting")
    accounting = accounting if isinstance(accounting, Mapping) else None
    m = data.metrics
    if accounting is not None:
        rejected = accounting.get("rejected") or {}
        totals = {"emitted": accounting.get("emitted"), "used": accounting.get("used"),
                  "rejected": sum(rejected.values()) if isinstance(rejected, Mapping) else rejected,
                  "lost": accounting.get("lost")}
    elif "lines_expected" in m:
        totals = {"emitted": m.get("lines_expected"), "used": m.get("moving_lines"),
                  "lost": m.get("lines_lost")}
    else:
        raise Unavailable(data.missing.get("telemetry", "no telemetry") + "; and no line accounting")
    fig, axes = new_figure(1, 3.0)
    ax = axes[0, 0]
    names = [k for k, v in totals.items() if v is not None]
    ax.bar(names, [float(totals[k]) for k in names], color=[COLORS[k] for k in names])
    ax.set_ylabel("lines (whole run)")
    ax.set_title(f"totals only: {data.missing.get('telemetry', 'no per-second telemetry')}", fontsize=9,
                 y=1.0)
    return fig


# -- fault timeline ---------------------------------------------------------------------------------------

def draw_faults(data: RunData) -> Figure:
    """Each scheduled fault as a bar from its begin to its end (simulated time), with what it did."""
    faults = data.result.get("faults") or []
    if not faults:
        raise NotApplicable("no faults were scheduled")
    end_s = _float(data.metrics.get("sim_s"))
    fig, axes = new_figure(1, max(1.6, 0.5 * len(faults) + 1.2), left_in=0.6)
    ax = axes[0, 0]
    for i, fault in enumerate(faults):
        begin = _float(fault.get("begin_s"))
        end = _float(fault.get("end_s")) if fault.get("end_s") is not None else end_s
        if not math.isfinite(end):
            end = begin + 1.0
        width = max(end - begin, 0.05)
        ax.barh(i, width, left=begin, color="tab:red", alpha=0.6)
        effects = fault.get("effects") or {}
        said = ", ".join(f"{k} {v}" for k, v in effects.items()) or "no effect counted"
        ax.annotate(f"{fault.get('target')}.{fault.get('kind')}: {said}", (begin, i), xytext=(3, 0),
                    textcoords="offset points", va="center", fontsize=8)
    origin = data.metrics.get("faults_origin_s")
    if isinstance(origin, int | float) and math.isfinite(origin):
        ax.axvline(float(origin), color="k", lw=0.8, ls=":", label="armed (the onboard's first command)")
        ax.legend(loc="lower right", fontsize=7)
    for t_s, level, previous in alarm_changes(data):
        if level > previous:
            ax.axvline(t_s, color=LEVEL_COLORS.get(level, "k"), lw=1)
    ax.set_yticks(range(len(faults)), [f"#{f.get('index', i)}" for i, f in enumerate(faults)])
    ax.set_ylim(-0.7, len(faults) - 0.3)
    ax.set_xlabel("simulated time (s); coloured lines: alarms rising")
    _shade_phases(ax, data)
    return fig


# -- the criteria against their limits --------------------------------------------------------------------

def margin(criterion: Mapping[str, Any]) -> float:
    """How far a measured value is inside its limit, as a fraction of the limit (< 0: outside; NaN: none)."""
    value, op, threshold = criterion.get("value"), criterion.get("op"), criterion.get("threshold")
    if not isinstance(value, int | float) or value != value:
        return float("nan")
    if isinstance(threshold, list) and len(threshold) == 2:
        lo, hi = float(threshold[0]), float(threshold[1])
        half = max((hi - lo) / 2, 1e-12)
        return min(value - lo, hi - value) / half
    limit = float(threshold) if isinstance(threshold, int | float) else float("nan")
    scale = max(abs(limit), 1.0) if op == "==" else max(abs(limit), 1e-12)
    if op in ("<", "<="):
        return (limit - value) / scale
    if op in (">", ">="):
        return (value - limit) / scale
    return -abs(value - limit) / scale


def draw_criteria(data: RunData) -> Figure:
    """Every criterion's distance to its limit (a fraction of it): green inside, red outside."""
    criteria: Sequence[Mapping[str, Any]] = data.result.get("criteria") or []
    if not criteria:
        raise Unavailable("the run judged no criterion" + (f": {data.result['error']}"
                                                           if data.result.get("error") else ""))
    fig, axes = new_figure(1, max(1.8, 0.42 * len(criteria) + 1.0), left_in=2.8)
    ax = axes[0, 0]
    y = np.arange(len(criteria))[::-1]
    for yi, c in zip(y, criteria, strict=True):
        m = margin(c)
        passed = bool(c.get("passed"))
        if passed and c.get("op") == "==":
            m = 1.0  # holds exactly
        shown = -1.0 if math.isnan(m) else float(np.clip(m, -1.0, 1.0))
        ax.plot([shown], [yi], "o", ms=4, color="tab:green" if passed else "tab:red")
        ax.barh(yi, shown, color="tab:green" if passed else "tab:red",
                hatch="//" if math.isnan(m) else None)
        unit = unit_of(str(c.get("metric", "")))
        label = "no value" if math.isnan(m) else f"{number(c.get('value'))} {unit}".strip()
        ax.annotate(label, (shown, yi), xytext=(4 if shown >= 0 else -4, 0), textcoords="offset points",
                    ha="left" if shown >= 0 else "right", va="center", fontsize=8)
    ax.axvline(0, color="k", lw=1)
    ax.set_yticks(y, [str(c.get("metric")) for c in criteria], fontsize=8)
    ax.set_xlim(-1.6, 1.6)
    ax.set_xlabel("margin to the limit (a fraction of it, clipped to +-1; an equality that holds: 1): "
                  "right of 0 passes, left fails", fontsize=8)
    return fig


def _prefixed(*prefixes: str, names: Sequence[str] = ()) -> Callable[[str], bool]:
    return lambda metric: metric.startswith(prefixes) or metric in names


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("criteria", "The criteria against their limits",
               "Each criterion's measured value as its margin to the limit.", draw_criteria, lambda m: True),
    FigureSpec("height_maps", "Height maps (as the paper's Figure 7)",
               f"Mean height per {MAP_CELL_M * 100:g} cm cell over the paper's region (X -1.3..0.8 m, "
               "Y 1..3 m) in the rover's start-level frame: the true surface, the standing reference scan, "
               "and the moving scan without and with attitude compensation, on one colour scale.",
               draw_height_maps,
               _prefixed("compensated_truth", "reference_points")),
    FigureSpec("mesh_errors", "Mesh error (as the paper's Figure 9)",
               "Mean |Z - Z'| of the moving scan against the mesh of the standing scan, std as error bars; "
               "the paper's bars beside them where the scenario reproduces its experiment; dashed: the "
               "criteria's limits.", draw_mesh_errors,
               _prefixed("compensated_mesh", "uncompensated_mesh", "compensated_over")),
    FigureSpec("slip", "Travel and slip against the truth (as the paper's Figure 16)",
               "Top: the estimated travel of each moving line against the true travel. Bottom: the true "
               "slip, the filtered estimate with its 1-sigma band, raw equation 4 and the spline; dotted "
               "lines at each alarm threshold and when the true slip passes it; solid lines when an alarm "
               "rose.",
               draw_slip, _prefixed("slip_", "travel_", "caution_", "warning_", "stuck_", "alarm",
                                    names=("false_alarms", "truth_blocked_s"))),
    FigureSpec("attitude", "Attitude and tilt over time",
               "True pitch and roll, the sensor's measured values (with its error), the attitude the onboard "
               "used for each line, and the LRF tilt angle; shaded: the moving part where the run says it.",
               draw_attitude, _prefixed("pitch_", "roll_", "attitude_")),
    FigureSpec("lines", "Scan lines per second",
               "Lines the bench's LRF emitted, and those the onboard used, rejected and lost, per second "
               "(a gap in the telemetry moves its rejected and lost counts to the second after it).",
               draw_lines, _prefixed("lines_", "onboard_lines", "bench_lines", "bench_scans", "emitted_",
                                     "lost_", "corrupt_", names=("reference_lines", "moving_lines"))),
    FigureSpec("faults", "Fault timeline",
               "Each scheduled fault from its begin to its end, with what the bench's fault log says it did.",
               draw_faults, _prefixed("fault", "bench_fault", "onboard_exit", "onboard_failure")),
)
"""The report's figures in page order."""


def figure_for(metric: str, available: Sequence[str]) -> str:
    """The figure that shows a metric best among those made (the criteria figure if no other does)."""
    for spec in FIGURES[1:]:
        if spec.name in available and spec.shows(metric):
            return spec.name
    return "criteria"
