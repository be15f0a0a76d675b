"""Stuck risk at a glance: the level as a large coloured state, time since entered, trend, time to stuck."""

from __future__ import annotations

import math

from PySide6 import QtCore, QtWidgets

from gse.models.ground import GroundModel
from gse.models.trend import Trend, TrendConfig, fit_trend
from gse.ui.theme import LEVEL_COLOURS, STALE_COLOUR


class RiskPanel(QtWidgets.QFrame):
    """The big state box; refresh() recomputes the trend from the store."""

    def __init__(self, trend: TrendConfig | None = None, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.trend_config = trend or TrendConfig()
        self.setFrameShape(QtWidgets.QFrame.Shape.StyledPanel)
        self.state = QtWidgets.QLabel("NO DATA")
        self.state.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        self.state.setMinimumHeight(70)
        self.since = QtWidgets.QLabel("")
        self.trend = QtWidgets.QLabel("")
        self.trend.setWordWrap(True)
        self.trend.setToolTip(
            "Weighted linear fit of the slip over the last window of onboard time (weights 1/sigma^2); "
            "projected time to the stuck threshold = (threshold - fitted slip) / slope, shown only when "
            "the slope exceeds k sigma; its +- is the first-order propagated 1-sigma.")
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.state)
        layout.addWidget(self.since)
        layout.addWidget(self.trend)
        self.last_text = ""
        self._paint(0, stale=False, text="NO DATA")

    def _paint(self, level: int, stale: bool, text: str) -> None:
        colour = STALE_COLOUR if stale else LEVEL_COLOURS.get(level, "#888888")
        if (colour, text) == getattr(self, "_painted", None):
            return                                # restyling costs more than the rest of the panel
        self._painted = (colour, text)
        self.state.setText(text)
        self.state.setStyleSheet(f"background:{colour}; color:white; font-size:30px; font-weight:bold;"
                                 "border-radius:6px;")

    def refresh(self, ground: GroundModel) -> None:
        """Show the current level, time since it was entered, and the trend."""
        lvl = ground.level
        if not math.isfinite(lvl.entered_t_s):           # no state yet (or a replay sought back before it)
            self._paint(0, stale=False, text="NO DATA")
            self.since.setText("")
            self.trend.setText("")
            self.last_text = ""
            return
        name = ground.level_name().upper()
        stale = ground.alarms.stale
        self._paint(lvl.level, stale, f"{name}{'  (STALE)' if stale else ''}")
        self.since.setText(f"{name.lower()} for {lvl.since_s():.1f} s "
                           f"(since onboard t={lvl.entered_t_s:.2f} s)")
        st = ground.store.rover["state"]
        trend = fit_trend(st.t(), st.column("slip"), st.column("slip_sigma"), ground.stuck_threshold,
                          self.trend_config)
        self.trend.setText(describe_trend(trend, ground.stuck_threshold, self.trend_config))
        self.last_text = f"{self.state.text()} | {self.since.text()} | {self.trend.text()}"


def describe_trend(trend: Trend | None, threshold: float, cfg: TrendConfig) -> str:
    """The trend line of the panel."""
    if trend is None:
        return f"trend: fewer than {cfg.min_points} slip estimates in the last {cfg.window_s:g} s"
    head = (f"slip {trend.slip:.3f} +- {trend.slip_sigma:.3f}, trend {trend.slope_per_s:+.4f} "
            f"+- {trend.slope_sigma_per_s:.4f} /s over {cfg.window_s:g} s")
    if trend.time_to_stuck_s is None:
        return f"{head}; not heading for stuck ({threshold:g})"
    if trend.time_to_stuck_s == 0.0:
        return f"{head}; AT the stuck threshold {threshold:g}"
    sigma = trend.time_to_stuck_sigma_s
    return f"{head}; stuck ({threshold:g}) in {trend.time_to_stuck_s:.1f} +- {sigma:.1f} s"
