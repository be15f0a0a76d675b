"""The alarms panel (acknowledge, acknowledge all, shelve with expiry, stale); the history (filter, CSV)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

from gse.models.alarm_history import EVENTS, HistoryEntry
from gse.models.alarms import AlarmModel, AlarmState
from gse.ui.theme import LEVEL_COLOURS, STALE_COLOUR

COLUMNS = ("level", "state", "value", "threshold", "sigma", "since t (s)", "persistence (s)", "count",
           "shelved until", "since (UTC)")
ACK_KEY, ACK_ALL_KEY = "A", "Shift+A"
"""Keyboard shortcuts: acknowledge the selected alarms, acknowledge all (anywhere in the window)."""
HISTORY_COLUMNS = ("event", "onboard t (s)", "UTC", "level", "value", "threshold", "sigma", "state", "note")


def _fmt(value: float | None, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return f"{value:.{digits}f}"


class AlarmBar:
    """The controls under an alarm table: acknowledge, acknowledge all, shelve for N minutes, unshelve."""

    def __init__(self, acknowledge: Callable[[], None], acknowledge_all: Callable[[], None],
                 shelve: Callable[[], None], unshelve: Callable[[], None], label: str | None = None) -> None:
        self.ack_button = QtWidgets.QPushButton("Acknowledge")
        self.ack_all_button = QtWidgets.QPushButton("Acknowledge all")
        self.shelve_button = QtWidgets.QPushButton("Shelve for")
        self.shelve_minutes = QtWidgets.QDoubleSpinBox()
        self.shelve_minutes.setRange(0.1, 480.0)
        self.shelve_minutes.setValue(10.0)
        self.shelve_minutes.setSuffix(" min")
        self.unshelve_button = QtWidgets.QPushButton("Unshelve")
        for button, slot in ((self.ack_button, acknowledge), (self.ack_all_button, acknowledge_all),
                             (self.shelve_button, shelve), (self.unshelve_button, unshelve)):
            button.clicked.connect(slot)
        self.layout = QtWidgets.QHBoxLayout()
        if label:
            self.layout.addWidget(QtWidgets.QLabel(label))
        for w in (self.ack_button, self.ack_all_button, self.shelve_button, self.shelve_minutes,
                  self.unshelve_button):
            self.layout.addWidget(w)
        self.layout.addStretch(1)


class AlarmsPanel(QtWidgets.QWidget):
    """The active alarms; ``on_ack(keys, all_)`` is called with what the operator acknowledged."""

    def __init__(self, model: AlarmModel, now: Callable[[], float],
                 on_ack: Callable[[list[tuple[str, int]], bool], None] | None = None,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.model, self.now, self.on_ack = model, now, on_ack
        self.stale = QtWidgets.QLabel("")
        self.table = QtWidgets.QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.verticalHeader().setVisible(False)
        self.table.resizeColumnsToContents()     # on new rows only: sizing on every change is costly
        bar = AlarmBar(self.acknowledge_selected, self.acknowledge_all, self.shelve_selected,
                       self.unshelve_selected)
        self.ack_button, self.ack_all_button = bar.ack_button, bar.ack_all_button
        self.shelve_button, self.shelve_minutes, self.unshelve_button = (
            bar.shelve_button, bar.shelve_minutes, bar.unshelve_button)
        self.shortcuts = []
        for key, slot, button in ((ACK_KEY, self.acknowledge_selected, self.ack_button),
                                  (ACK_ALL_KEY, self.acknowledge_all, self.ack_all_button)):
            shortcut = QtGui.QShortcut(QtGui.QKeySequence(key), self)
            shortcut.setContext(QtCore.Qt.ShortcutContext.WindowShortcut)
            shortcut.activated.connect(slot)
            button.setToolTip(f"shortcut: {key}")
            self.shortcuts.append(shortcut)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.stale)
        layout.addWidget(self.table, 1)
        layout.addLayout(bar.layout)
        self.keys: list[tuple[str, int]] = []
        self._shown_rows: dict[int, tuple[tuple[str, ...], tuple[int, bool, bool]]] = {}
        """What each table row shows now (cells and look): a row that would not change is not redrawn."""
        self._utc_of: object = None
        self._utc_read, self._utc = 0, dict[int, str]()
        """The UTC of each occurrence's latest raise, read from the history (``_raised_utc``)."""
        self.refresh()

    def select(self, level: int) -> None:
        """Select the row of a level (for keyboard users and tests)."""
        self.table.clearSelection()
        for row, key in enumerate(self.keys):
            if key[1] == level:
                self.table.selectRow(row)

    def selected(self) -> list[tuple[str, int]]:
        """Keys of the selected rows."""
        rows = sorted({i.row() for i in self.table.selectedIndexes()})
        return [self.keys[r] for r in rows if r < len(self.keys)]

    def acknowledge_selected(self) -> None:
        """Acknowledge the selected alarms (and send the acks up)."""
        keys = [k for k in self.selected() if self.model.acknowledge(k, self.now())]
        if keys and self.on_ack:
            self.on_ack(keys, False)
        self.refresh()

    def acknowledge_all(self) -> None:
        """Acknowledge every unacknowledged alarm (and send one ack-all up)."""
        keys = self.model.acknowledge_all(self.now())
        if self.on_ack:
            self.on_ack(keys, True)
        self.refresh()

    def shelve_selected(self) -> None:
        """Shelve the selected alarms for the set minutes."""
        for key in self.selected():
            self.model.shelve(key, self.shelve_minutes.value() * 60.0, self.now())
        self.refresh()

    def unshelve_selected(self) -> None:
        """Take the selected alarms off the shelf."""
        for key in self.selected():
            self.model.unshelve(key, self.now())
        self.refresh()

    def refresh(self) -> None:
        """Redraw the table and the stale banner from the model."""
        m = self.model
        if m.stale:
            age = self.now() - m.last_rx_s if m.last_rx_s is not None else math.nan
            banner = (f"STALE: no telemetry for {age:.1f} s (limit {m.stale_after_s:g} s); "
                      "values below are the last received")
        else:
            banner = "telemetry fresh"
        if banner != self.stale.text():
            self.stale.setText(banner)
        if getattr(self, "_styled", None) is not m.stale:
            self._styled = m.stale
            self.stale.setStyleSheet(f"background:{STALE_COLOUR}; color:white; font-weight:bold; padding:3px"
                                     if m.stale else "color:#2e8b57; padding:3px")
        alarms = m.shown()
        keys = [a.key for a in alarms]
        selected = set(self.selected())
        grew = len(alarms) > self.table.rowCount()
        if len(alarms) != self.table.rowCount():
            self.table.setRowCount(len(alarms))
            self._shown_rows = {}
        for row, a in enumerate(alarms):
            shelved = "" if a.shelved_until_s is None else f"in {a.shelved_until_s - self.now():.0f} s"
            cells = (a.name.upper(), a.state_text(), _fmt(a.value), _fmt(a.threshold), _fmt(a.sigma),
                     _fmt(a.since_t_s, 2), _fmt(a.persistence_s(), 1), str(a.count), shelved,
                     self._raised_utc(a.occurrence))
            muted = a.state in (AlarmState.SHELVED, AlarmState.SUPPRESSED)
            look = (a.level, muted, a.state in (AlarmState.UNACK, AlarmState.RTN_UNACK))
            if self._shown_rows.get(row) == (cells, look):
                continue                          # only what changed is touched (an alarm storm stays cheap)
            self._shown_rows[row] = (cells, look)
            for col, text in enumerate(cells):
                item = self.table.item(row, col)
                if item is None:
                    item = QtWidgets.QTableWidgetItem()
                    self.table.setItem(row, col, item)
                item.setText(text)
                self._style(item, look, col)
        if grew:
            self.table.resizeColumnsToContents()
        if keys != self.keys:
            self.keys = keys
            for row, key in enumerate(keys):
                if key in selected:
                    self.table.selectRow(row)

    def _raised_utc(self, occurrence: int) -> str:
        """When the alarm (its occurrence) was last raised, UTC, from the history (read once per entry)."""
        history = self.model.history
        if self._utc_of is not history:
            self._utc_of, self._utc_read, self._utc = history, 0, {}
        for e in history.entries[self._utc_read:]:
            if e.event == "raised":
                self._utc[e.occurrence] = e.utc
        self._utc_read = len(history.entries)
        return self._utc.get(occurrence, "")

    @staticmethod
    def _style(item: QtWidgets.QTableWidgetItem, look: tuple[int, bool, bool], col: int) -> None:
        level, muted, bold = look
        if col == 0:
            colour = "#dddddd" if muted else LEVEL_COLOURS.get(level, "#888888")
            item.setBackground(QtGui.QColor(colour))
            item.setForeground(QtGui.QColor("white" if not muted else "#555555"))
        font = item.font()
        font.setBold(bold)
        item.setFont(font)


class HistoryPanel(QtWidgets.QWidget):
    """The alarm history, filtered by event, level and text, exportable as CSV."""

    def __init__(self, model: AlarmModel, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.model = model
        self.event_filter = QtWidgets.QComboBox()
        self.event_filter.addItems(["all events", *EVENTS])
        self.level_filter = QtWidgets.QComboBox()
        self.level_filter.addItems(["all levels", "caution", "warning", "stuck"])
        self.text_filter = QtWidgets.QLineEdit()
        self.text_filter.setPlaceholderText("text filter")
        self.export_button = QtWidgets.QPushButton("Export CSV...")
        self.export_button.clicked.connect(self._export_dialog)
        for combo in (self.event_filter, self.level_filter):
            combo.currentIndexChanged.connect(self.refresh)
        self.text_filter.textChanged.connect(self.refresh)
        bar = QtWidgets.QHBoxLayout()
        self.export_status = QtWidgets.QLabel("")
        for w in (self.event_filter, self.level_filter, self.text_filter, self.export_button,
                  self.export_status):
            bar.addWidget(w)
        self.table = QtWidgets.QTableWidget(0, len(HISTORY_COLUMNS))
        self.table.setHorizontalHeaderLabels(HISTORY_COLUMNS)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.horizontalHeader().setStretchLastSection(True)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addLayout(bar)
        layout.addWidget(self.table, 1)
        self._shown = 0

    def entries(self) -> list[HistoryEntry]:
        """The entries that pass the filter."""
        event = self.event_filter.currentText()
        level = self.level_filter.currentIndex()
        return self.model.history.filter(events=None if event == "all events" else [event],
                                         levels=None if level == 0 else [level], text=self.text_filter.text())

    def refresh(self) -> None:
        """Redraw the table."""
        rows = self.entries()
        self.table.setRowCount(len(rows))
        for r, e in enumerate(rows):
            cells = (e.event, _fmt(e.t_s, 2), e.utc, e.name, _fmt(e.value), _fmt(e.threshold), _fmt(e.sigma),
                     e.state, e.note)
            for c, text in enumerate(cells):
                self.table.setItem(r, c, QtWidgets.QTableWidgetItem(text))
        self.table.resizeColumnsToContents()  # every cell whole (a UTC, a state); the note takes the rest
        self._shown = len(self.model.history)

    def refresh_if_changed(self) -> None:
        """Redraw only when the history grew and the panel is on screen."""
        if len(self.model.history) != self._shown and self.isVisible():
            self.refresh()

    def showEvent(self, event: QtGui.QShowEvent) -> None:  # noqa: N802 (Qt's name)
        """Brought on screen: bring the table up to date."""
        self.refresh()
        super().showEvent(event)

    def export(self, path: Path) -> Path:
        """Write the filtered entries as CSV."""
        return self.model.history.export_csv(Path(path), self.entries())

    def _export_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Export alarm history", "alarms.csv",
                                                        "CSV (*.csv)")
        if path:
            self.save(Path(path))

    def save(self, path: Path) -> bool:
        """Export as the button does: what was written, or why not, is said beside the button."""
        try:
            self.export(path)
        except OSError as exc:
            self.export_status.setText(f"not exported: {path}: {exc.strerror or exc}")
            self.export_status.setStyleSheet("color:#c0392b; font-weight:bold")
            return False
        self.export_status.setText(f"exported {len(self.entries())} rows to {path}")
        self.export_status.setStyleSheet("")
        return True

