"""Live plots against ONBOARD time: slip (sigma band, limit lines), travel, attitude and tilt, lines/s.

The time axis gives each tick's onboard seconds and, under it, the UTC of that onboard time (the tool's
mapping, gse/models/onboard_utc.py: the UTC the latest heartbeat came); the hover readout gives both."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from gse.models.alarms import LIMIT_LEVEL_NAMES
from gse.models.limits import Limit
from gse.models.onboard_utc import clock_text, date_text
from gse.models.store import Channel, TelemetryStore
from gse.ui.theme import BENCH_PEN, LEVEL_COLOURS, pen

pg.setConfigOptions(antialias=False, background="w", foreground="k")
LEVEL_ORDER = ((1, "caution"), (2, "warning"), (3, "stuck"))
MARK_BRUSHES = {level: pg.mkBrush(colour) for level, colour in LEVEL_COLOURS.items()}
"""One brush per level, made once (a new brush per point re-renders the symbols)."""


MAX_LINE_GAP_S = 1.0
"""Onboard time between two samples beyond which a curve is broken, not drawn across (a reference sweep
or a silent link is no straight line from the last value to the next)."""


def with_gaps(t: np.ndarray, get: Callable[[str], np.ndarray], names: tuple[str, ...],
              gap_s: float = MAX_LINE_GAP_S) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(t, {name: column}) with a NaN row just after and just before every gap longer than gap_s."""
    cols = {n: np.asarray(get(n), dtype=float) for n in names}
    at = np.flatnonzero(np.diff(t) > gap_s)
    if not len(at):
        return t, cols
    eps = 1e-6
    t = np.insert(np.asarray(t, dtype=float), np.repeat(at + 1, 2),
                  np.column_stack((t[at] + eps, t[at + 1] - eps)).ravel())
    return t, {n: np.insert(c, np.repeat(at + 1, 2), np.nan) for n, c in cols.items()}


MAX_POINTS = 2000
"""Points drawn of a curve at most: a longer window (``all`` on a shift) is decimated to each bucket's
lowest and highest value (no peak lost), so a redraw costs the same however long the session."""


def decimated(t: np.ndarray, cols: dict[str, np.ndarray],
              max_points: int = MAX_POINTS) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(t, {name: column}) with at most about ``max_points`` rows: each bucket of rows as its first and last
    time carrying the bucket's lowest and highest value of each column (NaN only where all were NaN)."""
    n = len(t)
    if n <= max_points:
        return t, cols
    size = -(-n // (max_points // 2))
    whole = n - n % size
    tb = np.asarray(t[:whole]).reshape(-1, size)
    t_out = np.column_stack((tb[:, 0], tb[:, -1])).ravel()
    out = {}
    for name, c in cols.items():
        cb = np.asarray(c[:whole], dtype=float).reshape(-1, size)
        out[name] = np.column_stack((np.fmin.reduce(cb, axis=1), np.fmax.reduce(cb, axis=1))).ravel()
        out[name] = np.concatenate((out[name], c[whole:]))
    return np.concatenate((t_out, t[whole:])), out


def rates_per_s(t: np.ndarray, counts: np.ndarray, bin_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-second rates of a cumulative counter: (bin end times, increase / bin length)."""
    ok = np.isfinite(t) & np.isfinite(counts)
    t, counts = t[ok], counts[ok]
    if len(t) < 2:
        return np.empty(0), np.empty(0)
    edges = np.arange(t[0], t[-1] + bin_s, bin_s)
    at = np.interp(edges, t, counts)
    return edges[1:], np.maximum(np.diff(at), 0.0) / bin_s


TIME_LABEL = "onboard time (s)"
"""The time axis's label before the mapping to UTC is known (no heartbeat yet)."""


class OnboardUtcAxis(pg.AxisItem):  # type: ignore[misc]  # pyqtgraph has no type hints
    """A bottom time axis: each tick's onboard seconds and, on a second line, its UTC (HH:MM:SS, decimals
    when the ticks are closer than a second); the label names the UTC date."""

    def __init__(self) -> None:
        super().__init__("bottom")
        self.enableAutoSIPrefix(False)              # onboard seconds as seconds, never "ks", on a shift
        self.offset_s = math.nan
        """UTC (epoch s) minus onboard time; NaN: unknown (the ticks give onboard time alone)."""

    def set_offset(self, offset_s: float) -> None:
        """Map onboard time to UTC by this offset from now on; the ticks are redrawn when it moves by a
        millisecond or more (or becomes known or unknown)."""
        old = self.offset_s
        if (math.isnan(old) and math.isnan(offset_s)) or abs(old - offset_s) < 1e-3:
            return
        self.offset_s = offset_s
        date = date_text(offset_s + self.range[1]) if math.isfinite(offset_s) else ""
        self.setLabel(f"{TIME_LABEL}, UTC {date}" if date else TIME_LABEL)
        self.picture = None                         # pyqtgraph caches the drawn ticks
        self.update()

    def tickStrings(self, values: list[float], scale: float, spacing: float) -> list[str]:  # noqa: N802 (pyqtgraph's name)
        """Onboard seconds, and under each the UTC of that onboard time when the mapping is known."""
        onboard: list[str] = super().tickStrings(values, scale, spacing)
        if not math.isfinite(self.offset_s):
            return onboard
        return [f"{text}\n{clock_text(v + self.offset_s, spacing)}" for text, v in zip(onboard, values,
                                                                                        strict=True)]


class HoverReadout:
    """Hovering a plot reads the nearest sample of each curve at that onboard time."""

    def __init__(self, plot: pg.PlotItem, curves: dict[str, pg.PlotDataItem],
                 axis: OnboardUtcAxis | None = None) -> None:
        self.plot, self.curves, self.axis = plot, curves, axis
        self.text = pg.TextItem(anchor=(0, 1), color="k", fill=pg.mkBrush(255, 255, 255, 220))
        self.text.setZValue(100)
        plot.addItem(self.text, ignoreBounds=True)
        self.text.hide()
        self.proxy = pg.SignalProxy(plot.scene().sigMouseMoved, rateLimit=30, slot=self._moved)

    def _moved(self, event: tuple[Any, ...]) -> None:  # pyqtgraph's SignalProxy: (scene position,)
        pos = event[0]
        if not self.plot.sceneBoundingRect().contains(pos):
            self.text.hide()
            return
        x = self.plot.vb.mapSceneToView(pos).x()
        self.show_at(x)

    def show_at(self, t_s: float) -> str:
        """Show (and return) the readout at onboard time t_s."""
        parts = [f"t={t_s:.2f} s"]
        if self.axis is not None and math.isfinite(self.axis.offset_s):
            parts[0] += f" (UTC {clock_text(t_s + self.axis.offset_s, 0.001)})"
        for name, curve in self.curves.items():
            xs, ys = curve.getData()
            if xs is None or not len(xs):
                continue
            i = int(np.clip(np.searchsorted(xs, t_s), 0, len(xs) - 1))
            parts.append(f"{name}={ys[i]:.4g}")
        text = "  ".join(parts)
        self.text.setText(text)
        (x0, _), (_, y1) = self.plot.vb.viewRange()
        self.text.setPos(x0, y1)
        self.text.show()
        return text


class LivePlots(QtWidgets.QWidget):
    """Four linked plots; they scroll over the last ``span_s`` of onboard time unless paused."""

    def __init__(self, span_s: float = 30.0, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.span_s, self.paused = span_s, False
        self._shown_rows: dict[str, tuple[int, int, int, int, float]] = {}
        """Per channel: the rows its curves show (``_unchanged``)."""
        self.view = pg.GraphicsLayoutWidget()
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        bar = QtWidgets.QHBoxLayout()
        self.pause_button = QtWidgets.QPushButton("Pause plots")
        self.pause_button.setCheckable(True)
        self.pause_button.toggled.connect(self.set_paused)
        self.span = QtWidgets.QComboBox()
        self.span.addItems(["10 s", "30 s", "60 s", "120 s", "all"])
        self.span.setCurrentText("30 s")
        self.span.currentTextChanged.connect(self._span_changed)
        bar.addWidget(self.pause_button)
        bar.addWidget(QtWidgets.QLabel("window"))
        bar.addWidget(self.span)
        bar.addStretch(1)
        layout.addLayout(bar)
        layout.addWidget(self.view, 1)
        self._build()

    def _build(self) -> None:
        v = self.view
        self.slip_plot = v.addPlot(row=0, col=0, title="slip ratio (onboard time)")
        self.travel_plot = v.addPlot(row=1, col=0, title="travel (m)")
        self.att_plot = v.addPlot(row=2, col=0, title="pitch, roll, tilt (deg)")
        self.time_axis = OnboardUtcAxis()
        """The one time axis with numbers (under the last plot): onboard seconds and their UTC."""
        self.lines_plot = v.addPlot(row=3, col=0, title="scan lines per second",
                                    axisItems={"bottom": self.time_axis})
        for p in (self.slip_plot, self.travel_plot, self.att_plot, self.lines_plot):
            p.showGrid(x=True, y=True, alpha=0.3)
            # the rows are cut to the window and decimated before they are set (``decimated``): pyqtgraph's
            # own clipping and downsampling would process every curve again at each scroll of the view
            p.addLegend(offset=(5, 5), labelTextSize="7pt")
            if p is self.lines_plot:
                p.setLabel("bottom", TIME_LABEL)
            else:                                 # one time axis with numbers: the others share it
                p.getAxis("bottom").setStyle(showValues=False)
            if p is not self.slip_plot:
                p.setXLink(self.slip_plot)
        sp = self.slip_plot
        self.sigma_hi = sp.plot(pen=pg.mkPen(None))
        self.sigma_lo = sp.plot(pen=pg.mkPen(None))
        self.band = pg.FillBetweenItem(self.sigma_lo, self.sigma_hi, brush=pg.mkBrush(30, 90, 200, 60))
        sp.addItem(self.band)
        self.slip = sp.plot(pen=pen("#1f4fbf", 2), name="slip (est.)")
        self.true_slip = sp.plot(pen=BENCH_PEN, name="true slip [bench]")
        self.alarm_marks: dict[int, pg.ScatterPlotItem] = {}
        """The alarm events as triangles, one item per level with its one brush (no per-point styling)."""
        for level, brush in MARK_BRUSHES.items():
            self.alarm_marks[level] = pg.ScatterPlotItem(size=9, symbol="t", brush=brush)
            sp.addItem(self.alarm_marks[level])
        self.limits: dict[int, pg.InfiniteLine] = {}
        for level, name in LEVEL_ORDER:
            line = pg.InfiniteLine(angle=0, movable=False, pen=pen(LEVEL_COLOURS[level], 1.5, dash=True),
                                   label=name, labelOpts={"position": 0.99, "color": LEVEL_COLOURS[level],
                                                          "anchors": [(1, 1), (1, 1)]})   # off the legend
            sp.addItem(line)
            self.limits[level] = line
        sp.setYRange(-0.05, 1.1)
        self._y_managed: dict[Any, bool] = {}
        """Per plot: its Y range set by ``_fit_y`` (True), or left where the operator panned or zoomed it."""
        for p in (self.travel_plot, self.att_plot, self.lines_plot):
            p.vb.sigRangeChangedManually.connect(lambda _, plot=p: self._y_managed.__setitem__(plot, False))
        self.attitude_limits: list[pg.InfiniteLine] = []
        """The pitch and roll limits' bounds on the attitude plot (``set_attitude_limits``)."""
        self.travel = self.travel_plot.plot(pen=pen("#1f4fbf", 2), name="estimated (filter)")
        self.travel_sum = self.travel_plot.plot(pen=pen("#6fa8dc", 1), name="estimated (sum of eq. 3)")
        self.travel_cmd = self.travel_plot.plot(pen=pen("#555555", 1.5), name="commanded")
        self.true_travel = self.travel_plot.plot(pen=BENCH_PEN, name="truth [bench]")
        self.pitch = self.att_plot.plot(pen=pen("#c0392b", 1.5), name="pitch")
        self.roll = self.att_plot.plot(pen=pen("#27ae60", 1.5), name="roll")
        self.tilt = self.att_plot.plot(pen=pen("#8e44ad", 1.5), name="tilt")
        self.accepted = self.lines_plot.plot(pen=pen("#27ae60", 1.5), name="accepted/s", stepMode=None)
        self.rejected = self.lines_plot.plot(pen=pen("#e67e22", 1.5), name="rejected/s")
        self.lost = self.lines_plot.plot(pen=pen("#c0392b", 1.5), name="lost/s")
        self.hover = {
            "slip": HoverReadout(sp, {"slip": self.slip, "true": self.true_slip}, self.time_axis),
            "travel": HoverReadout(self.travel_plot, {"est": self.travel, "cmd": self.travel_cmd,
                                                      "true": self.true_travel}, self.time_axis),
            "attitude": HoverReadout(self.att_plot, {"pitch": self.pitch, "roll": self.roll,
                                                     "tilt": self.tilt}, self.time_axis),
            "lines": HoverReadout(self.lines_plot, {"accepted": self.accepted, "rejected": self.rejected,
                                                    "lost": self.lost}, self.time_axis),
        }

    def _rows(self, ch: Channel, lo: float) -> tuple[np.ndarray, Callable[[str], np.ndarray], bool]:
        """The channel's rows from a second before ``lo``: times, a column getter, and whether they are
        what its curves show already."""
        sl = ch.window(lo - 1.0, math.inf)
        return ch.t()[sl], (lambda name: ch.column(name)[sl]), self._unchanged(ch, sl)

    def _slip_and_travel(self, state: Channel, truth: Channel, lo: float) -> None:
        t, col, same = self._rows(state, lo)
        tt, tcol, same_truth = self._rows(truth, lo)
        if same and same_truth:
            return
        t, cols = decimated(*with_gaps(t, col, ("slip", "slip_sigma", "filter_travel_m", "travel_sum_m",
                                                "travel_cmd_sum_m")))
        slip, sig = cols["slip"], cols["slip_sigma"]
        self.slip.setData(t, slip, connect="finite")
        self.sigma_hi.blockSignals(True)          # the band is rebuilt once, when its second edge is set
        self.sigma_hi.setData(t, np.nan_to_num(slip + sig, nan=0.0))
        self.sigma_hi.blockSignals(False)
        self.sigma_lo.setData(t, np.nan_to_num(slip - sig, nan=0.0))
        self.travel.setData(t, cols["filter_travel_m"], connect="finite")
        self.travel_sum.setData(t, cols["travel_sum_m"], connect="finite")
        self.travel_cmd.setData(t, cols["travel_cmd_sum_m"], connect="finite")
        tt, truths = decimated(*with_gaps(tt, tcol, ("true_slip", "true_travel_m")))
        self.true_slip.setData(tt, truths["true_slip"], connect="finite")
        self.true_travel.setData(tt, truths["true_travel_m"], connect="finite")
        self._fit_y(self.travel_plot, cols["filter_travel_m"], cols["travel_sum_m"], cols["travel_cmd_sum_m"],
                    truths["true_travel_m"])

    def _attitude(self, attitude: Channel, lo: float) -> None:
        ta, col, same = self._rows(attitude, lo)
        if same:
            return
        ta, cols = decimated(*with_gaps(ta, col, ("pitch_rad", "roll_rad", "tilt_rad")))
        degrees = {name: np.degrees(cols[name]) for name in ("pitch_rad", "roll_rad", "tilt_rad")}
        for curve, name in ((self.pitch, "pitch_rad"), (self.roll, "roll_rad"), (self.tilt, "tilt_rad")):
            curve.setData(ta, degrees[name], connect="finite")
        self._fit_y(self.att_plot, *degrees.values())

    def _lines(self, lines: Channel, lo: float) -> None:
        sl = lines.window(lo - 2.0, math.inf)
        if self._unchanged(lines, sl):
            return
        rates = []
        for curve, name in ((self.accepted, "accepted"), (self.rejected, "rejected"), (self.lost, "lost")):
            tr, rate = rates_per_s(lines.t()[sl], lines.column(name)[sl])
            tr, rated = decimated(tr, {name: rate})
            curve.setData(tr, rated[name])
            rates.append(rated[name])
        self._fit_y(self.lines_plot, *rates)

    def _alarm_marks(self, alarm: Channel, lo: float) -> None:
        tm, col, same = self._rows(alarm, lo)
        if same:
            return
        value, level = col("value"), col("level")
        known = np.isin(level, [lv for lv in self.alarm_marks if lv])
        for lv, marks in self.alarm_marks.items():
            on = (level == lv) if lv else ~known                 # an unknown level is drawn as level 0
            marks.setData(tm[on], value[on])

    def _fit_y(self, plot: pg.PlotItem, *columns: np.ndarray) -> None:
        """Fit the plot's Y range to its curves with room to spare: it moves only when a value leaves it or
        the values fill less than a third of it (each move redraws the axis, a redraw's costliest part).
        A plot the operator panned or zoomed keeps its range until the A button gives it back."""
        vb = plot.vb
        if vb.state["autoRange"][1] is not False:        # at the start, or the A button: fitted here instead
            vb.enableAutoRange(y=False)
            self._y_managed[plot] = True
        if not self._y_managed.get(plot):
            return
        finite = [c[np.isfinite(c)] for c in columns]
        values = np.concatenate(finite) if finite else np.empty(0)
        if not values.size:
            return
        lo, hi = float(values.min()), float(values.max())
        room = 0.1 * (hi - lo) if hi - lo > 1e-9 else max(0.5, 0.5 * abs(hi))    # flat: +-0.5 at least
        now_lo, now_hi = vb.viewRange()[1]
        if now_lo <= lo and hi <= now_hi and now_hi - now_lo <= 3.0 * (hi - lo + 2.0 * room):
            return
        vb.setYRange(lo - room, hi + room, padding=0.0)

    def set_attitude_limits(self, limits: tuple[Limit, ...]) -> None:
        """Horizontal lines on the attitude plot at each bound of the limits on pitch and roll (caution,
        warning, critical in their colours; pitch dashed, roll dotted), in degrees. They do not widen the
        plot's range: a line comes into view as the attitude nears it."""
        for line in self.attitude_limits:
            self.att_plot.removeItem(line)
        self.attitude_limits = []
        for lim in limits:
            what = {"attitude.pitch_rad": "pitch", "attitude.roll_rad": "roll"}.get(lim.channel)
            if what is None:
                continue
            scale = 1.0 if lim.unit == "deg" else math.degrees(1.0)        # the plot is in degrees
            style = QtCore.Qt.PenStyle.DashLine if what == "pitch" else QtCore.Qt.PenStyle.DotLine
            for level, (low, high) in lim.ranges().items():
                colour = LEVEL_COLOURS.get(level, "#888888")
                for bound in (low, high):
                    if not math.isfinite(bound):
                        continue
                    line = pg.InfiniteLine(pos=bound * scale, angle=0, movable=False,
                                           pen=pg.mkPen(colour, width=1, style=style),
                                           label=f"{what} {LIMIT_LEVEL_NAMES.get(level, level)}",
                                           labelOpts={"position": 0.02, "color": colour,
                                                      "anchors": [(0, 1), (0, 1)]})
                    self.att_plot.addItem(line, ignoreBounds=True)
                    self.attitude_limits.append(line)

    def set_thresholds(self, thresholds: dict[int, float]) -> None:
        """Move the caution/warning/stuck limit lines."""
        for level, value in thresholds.items():
            if level in self.limits and math.isfinite(value):
                self.limits[level].setValue(value)

    def set_paused(self, paused: bool) -> None:
        """Freeze the plots (they can be panned and hovered); unpause scrolls again."""
        self.paused = bool(paused)
        self.pause_button.setChecked(self.paused)

    def _span_changed(self, text: str) -> None:
        self.span_s = math.inf if text == "all" else float(text.split()[0])

    _empty = True

    def _unchanged(self, ch: Channel, sl: slice) -> bool:
        """True when the channel's rows in the window are those its curves show already (no new row, none
        scrolled out): their curves are not set again. Notes the rows shown otherwise."""
        t = ch.t()
        key = (id(ch), len(ch), sl.start, sl.stop, float(t[-1]) if len(t) else math.nan)
        if self._shown_rows.get(ch.name) == key:
            return True
        self._shown_rows = {**self._shown_rows, ch.name: key}
        return False

    def clear(self) -> None:
        """No data (a replay sought back before the first packet): every curve and mark emptied, once."""
        if self._empty:
            return
        self._empty = True
        self._shown_rows = {}
        for plot in (self.slip_plot, self.travel_plot, self.att_plot, self.lines_plot):
            for item in plot.listDataItems():
                item.setData([], [])
        for marks in self.alarm_marks.values():
            marks.setData([], [])

    def refresh(self, store: TelemetryStore, utc_offset_s: float = math.nan) -> None:
        """Redraw from the store (nothing when paused): only the rows inside the scrolled window;
        ``utc_offset_s`` maps its onboard time to UTC on the time axis (gse.models.onboard_utc)."""
        self.time_axis.set_offset(utc_offset_s)
        if self.paused:
            return
        latest = store.latest_t_s()
        if not math.isfinite(latest):
            self.clear()
            return
        self._empty = False
        lo = latest - self.span_s if math.isfinite(self.span_s) else -math.inf

        self._slip_and_travel(store.rover["state"], store.bench["truth"], lo)
        self._attitude(store.rover["attitude"], lo)
        self._lines(store.rover["lines"], lo)
        self._alarm_marks(store.rover["alarm"], lo)
        if not math.isfinite(lo):
            lo = min((c.t()[0] for c in store.rover.values() if len(c)), default=latest)
        self.slip_plot.setXRange(lo, latest, padding=0.01)
        # pyqtgraph settles auto ranges lazily, when painting starts; a range that moves then dirties the
        # scene again, and the view was painted twice per redraw; settled here, it is painted once
        self.view.scene().prepareForPaint()
