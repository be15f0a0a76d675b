"""The Event log tab: every event of the session (commands, replies, verification, alarms, restarts, the
link going stale and back, the archive), with its UTC and onboard time; filtered by kind and text,
exported as CSV."""

from __future__ import annotations

import math
from pathlib import Path

from PySide6 import QtWidgets

from gse.models.events import KINDS, Event, EventLog

COLUMNS = ("UTC", "onboard t (s)", "kind", "event")
SHOWN_MAX = 5000
"""Rows shown at most (the latest that pass the filter); the export and the archive hold every event."""


class EventsPanel(QtWidgets.QWidget):
    """The event log's table, newest last."""

    def __init__(self, log: EventLog, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.log = log
        self.kind_filter = QtWidgets.QComboBox()
        self.kind_filter.addItems(["all kinds", *KINDS])
        self.text_filter = QtWidgets.QLineEdit()
        self.text_filter.setPlaceholderText("text filter")
        self.export_button = QtWidgets.QPushButton("Export CSV...")
        self.export_button.clicked.connect(self._export_dialog)
        self.export_status = QtWidgets.QLabel("")
        self.kind_filter.currentIndexChanged.connect(self.refresh)
        self.text_filter.textChanged.connect(self.refresh)
        bar = QtWidgets.QHBoxLayout()
        for w in (self.kind_filter, self.text_filter, self.export_button, self.export_status):
            bar.addWidget(w)
        self.table = QtWidgets.QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.verticalHeader().setVisible(False)
        header = self.table.horizontalHeader()
        for col in range(len(COLUMNS) - 1):                  # UTC, onboard time and kind whole
            header.setSectionResizeMode(col, QtWidgets.QHeaderView.ResizeMode.ResizeToContents)
        header.setStretchLastSection(True)
        self.table.verticalHeader().setDefaultSectionSize(22)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addLayout(bar)
        layout.addWidget(self.table, 1)
        self._seen = (-1, "", "")

    def entries(self) -> list[Event]:
        """The events that pass the filter."""
        kind, needle = self.kind_filter.currentText(), self.text_filter.text().lower()
        return [e for e in self.log.entries if (kind == "all kinds" or e.kind == kind)
                and (not needle or needle in e.text.lower())]

    def refresh_if_changed(self) -> None:
        """Redraw when events were added (or the filter changed) and the tab is on screen."""
        key = (self.log.total, self.kind_filter.currentText(), self.text_filter.text())
        if key != self._seen and self.isVisible():
            self.refresh()

    def refresh(self) -> None:
        """Redraw the table."""
        self._seen = (self.log.total, self.kind_filter.currentText(), self.text_filter.text())
        rows = self.entries()[-SHOWN_MAX:]
        self.table.setRowCount(len(rows))
        for r, e in enumerate(rows):
            cells = (e.utc, f"{e.t_s:.2f}" if math.isfinite(e.t_s) else "", e.kind, e.text)
            for c, text in enumerate(cells):
                item = self.table.item(r, c)
                if item is None:
                    item = QtWidgets.QTableWidgetItem()
                    self.table.setItem(r, c, item)
                item.setText(text)
        self.table.scrollToBottom()

    def showEvent(self, event: object) -> None:  # noqa: N802 (Qt's name)
        """Brought on screen: bring the table up to date."""
        self.refresh()
        super().showEvent(event)  # type: ignore[arg-type]

    def save(self, path: Path) -> bool:
        """Export every event as CSV; what was written, or why not, is said beside the button."""
        try:
            Path(path).write_text(self.log.to_csv(), encoding="utf-8")
        except OSError as exc:
            self.export_status.setText(f"not exported: {path}: {exc.strerror or exc}")
            self.export_status.setStyleSheet("color:#c0392b; font-weight:bold")
            return False
        self.export_status.setText(f"exported {len(self.log.entries)} events to {path}")
        self.export_status.setStyleSheet("")
        return True

    def _export_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Export event log", "events.csv", "CSV (*.csv)")
        if path:
            self.save(Path(path))
