"""Stuck risk at a glance: the level as a large coloured state, time since entered, the measured slip and
the fitted trend (apart, each labelled), time to stuck, and the session (a rover restart starts a new one).

The level keeps its colour when the telemetry is stale: the box then says STALE and how long the rover has
been quiet beside it, with a dashed grey border; nothing turns grey that is not normal.
"""

from __future__ import annotations

import math

import numpy as np
from PySide6 import QtCore, QtWidgets

from gse.models.ground import GroundModel
from gse.models.store import Channel
from gse.models.summary import level_duration
from gse.models.trend import Trend, TrendConfig, fit_trend
from gse.ui.theme import LEVEL_COLOURS, STALE_COLOUR

AT_TOLERANCE = 5e-4
"""A slip within this of a threshold is AT it (the values are shown to 3 decimals); above it, ABOVE."""


def versus(value: float, threshold: float) -> str:
    """'AT' or 'ABOVE' the threshold, or '' below it."""
    if not (math.isfinite(value) and math.isfinite(threshold)):
        return ""
    if abs(value - threshold) < AT_TOLERANCE:
        return "AT"
    return "ABOVE" if value > threshold else ""


class RiskPanel(QtWidgets.QFrame):
    """The big state box; refresh() recomputes the trend from the store."""

    def __init__(self, trend: TrendConfig | None = None, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.trend_config = trend or TrendConfig()
        self.setFrameShape(QtWidgets.QFrame.Shape.StyledPanel)
        self.state = QtWidgets.QLabel("NO DATA")
        self.state.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        self.state.setMinimumHeight(70)
        self.age = QtWidgets.QLabel("")
        self.age.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        self.age.setVisible(False)
        self.since = QtWidgets.QLabel("")
        self.measured = QtWidgets.QLabel("")
        self.measured.setWordWrap(True)
        self.measured.setToolTip("The onboard's filtered slip of its latest moving line, with its 1-sigma.")
        self.trend = QtWidgets.QLabel("")
        self.trend.setWordWrap(True)
        self.trend.setToolTip(
            "Weighted linear fit of the slip over the last window of onboard time (weights 1/sigma^2); "
            "projected time to the stuck threshold = (threshold - fitted slip) / slope, shown only when "
            "the slope exceeds k sigma; its +- is the first-order propagated 1-sigma.")
        self.session = QtWidgets.QLabel("")
        self.session.setWordWrap(True)
        self.session.setVisible(False)
        self.session.setStyleSheet("background:#34495e; color:white; padding:2px")
        top = QtWidgets.QHBoxLayout()
        top.addWidget(self.state, 1)
        top.addWidget(self.age)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.session)
        layout.addLayout(top)
        for w in (self.since, self.measured, self.trend):
            layout.addWidget(w)
        self.last_text = ""
        self._paint(0, stale=False, text="NO DATA")

    def _paint(self, level: int, stale: bool, text: str) -> None:
        colour = LEVEL_COLOURS.get(level, "#888888")            # stale or not: the level's own colour
        if (colour, stale, text) == getattr(self, "_painted", None):
            return                                # restyling costs more than the rest of the panel
        self._painted = (colour, stale, text)
        self.state.setText(text)
        border = f"border:5px dashed {STALE_COLOUR};" if stale else ""
        self.state.setStyleSheet(f"background:{colour}; color:white; font-size:30px; font-weight:bold;"
                                 f"border-radius:6px; {border}")
        self.age.setVisible(stale)
        self.age.setStyleSheet(f"background:{STALE_COLOUR}; color:white; font-weight:bold; padding:6px;"
                               "border-radius:6px")

    def refresh(self, ground: GroundModel) -> None:
        """Show the current level, time since it was entered, the measured slip, the trend and the session."""
        self._session(ground)
        lvl = ground.level
        if not math.isfinite(lvl.entered_t_s):           # no state yet (or a replay sought back before it)
            self._paint(0, stale=False, text="NO DATA")
            for label in (self.since, self.measured, self.trend):
                label.setText("")
            self.last_text = ""
            return
        name = ground.level_name().upper()
        stale = ground.alarms.stale
        self._paint(lvl.level, stale, f"{name}{'  (STALE)' if stale else ''}")
        if stale:
            last = ground.alarms.last_rx_s
            age = ground.now() - last if last is not None else math.nan
            self.age.setText(f"no telemetry\nfor {age:.1f} s")
        entered, duration = level_duration(ground)
        self.since.setText(f"{name.lower()} for {duration:.1f} s (since onboard t={entered:.2f} s)")
        st = ground.store.rover["state"]
        self.measured.setText(describe_measured(latest_slip(st), ground.stuck_threshold))
        trend = fit_trend(st.t(), st.column("slip"), st.column("slip_sigma"), ground.stuck_threshold,
                          self.trend_config)
        self.trend.setText(describe_trend(trend, ground.stuck_threshold, self.trend_config))
        self.last_text = " | ".join(w.text() for w in (self.state, self.since, self.measured, self.trend))

    def _session(self, ground: GroundModel) -> None:
        if not ground.sessions:
            self.session.setVisible(False)
            return
        s = ground.sessions[-1]
        self.session.setText(f"SESSION {s['session']} from onboard t={s['first_t_s']:.2f} s: {s['reason']}")
        self.session.setVisible(True)


def latest_slip(state: Channel) -> dict[str, float] | None:
    """The latest state row with a slip estimate (a line without one says nothing of the slip)."""
    slip = state.column("slip")
    finite = np.flatnonzero(np.isfinite(slip))
    if not len(finite):
        return None
    i = int(finite[-1])
    sigma = state.column("slip_sigma")
    return {"t_s": float(state.t()[i]), "slip": float(slip[i]), "slip_sigma": float(sigma[i])}


def describe_measured(row: dict[str, float] | None, threshold: float) -> str:
    """The measured line: the onboard's latest slip, its sigma and time, and AT/ABOVE the stuck threshold."""
    if row is None or not math.isfinite(row["slip"]):
        return "measured slip: none yet"
    where = versus(row["slip"], threshold)
    rel = f"; {where} the stuck threshold {threshold:g}" if where else ""
    return (f"measured slip {row['slip']:.3f} +- {row['slip_sigma']:.3f} "
            f"(onboard, t={row['t_s']:.2f} s){rel}")


def describe_trend(trend: Trend | None, threshold: float, cfg: TrendConfig) -> str:
    """The trend line of the panel (the fit, labelled as such, never taken for the measured slip)."""
    if trend is None:
        return f"fitted trend: fewer than {cfg.min_points} slip estimates in the last {cfg.window_s:g} s"
    head = (f"fitted trend over {cfg.window_s:g} s: {trend.slip:.3f} +- {trend.slip_sigma:.3f} now, "
            f"{trend.slope_per_s:+.4f} +- {trend.slope_sigma_per_s:.4f} /s")
    if trend.time_to_stuck_s is None:
        return f"{head}; not heading for stuck ({threshold:g})"
    if trend.time_to_stuck_s == 0.0:
        return f"{head}; the fit is {versus(trend.slip, threshold) or 'AT'} the stuck threshold {threshold:g}"
    sigma = trend.time_to_stuck_sigma_s
    return f"{head}; stuck ({threshold:g}) in {trend.time_to_stuck_s:.1f} +- {sigma:.1f} s"
