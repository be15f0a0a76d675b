"""The Commands tab: every command with its verification stages and times, the command alarms (NO REPLY,
NOT DONE: acknowledge, shelve), a resend of the selected command, and the command log's CSV export."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable
from pathlib import Path

from PySide6 import QtGui, QtWidgets

from gse.models.commands import CommandRecord, CommandTracker
from gse.ui.alarms_panel import AlarmBar
from gse.ui.theme import LEVEL_COLOURS

COLUMNS = ("#", "command", "seq", "sent (UTC)", "onboard t (s)", "received (UTC, onboard t)", "accepted",
           "done", "result")
LOG_COLUMNS = ("number", "command", "values", "cmd_seq", "sent_utc", "sent_onboard_t_s", "tries", "reply_utc",
               "reply_onboard_t_s", "accepted", "reason", "detail", "done_utc", "done_onboard_t_s", "result",
               "resend_of")
"""The command log's CSV columns: every command with its send time, reply time and result."""
ALARM_COLUMNS = ("alarm", "state", "commands", "timeout (s)", "count")
RESULT_COLOURS = {"no reply": LEVEL_COLOURS[2], "refused": LEVEL_COLOURS[3], "not done": LEVEL_COLOURS[1],
                  "done": LEVEL_COLOURS[0]}


def _t(value: float) -> str:
    return f"{value:.2f}" if math.isfinite(value) else ""


def log_csv(records: list[CommandRecord]) -> str:
    """The command log as CSV (UTC and onboard time of the send, the reply and the effect; the result)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(LOG_COLUMNS)
    for r in records:
        values = " ".join(f"{k}={v}" for k, v in r.values.items())
        w.writerow((r.number, r.name, values, r.cmd_seq, r.sent_utc, _t(r.sent_t_s), r.tries, r.reply_utc,
                    _t(r.reply_t_s),
                    "" if r.accepted is None else int(r.accepted), r.reason, r.detail, r.done_utc,
                    _t(r.done_t_s), r.outcome, "" if r.resend_of is None else r.resend_of))
    return buf.getvalue()


class CommandsPanel(QtWidgets.QWidget):
    """The command table and the command alarms; ``resend(record)`` sends a command again (a new one)."""

    def __init__(self, tracker: CommandTracker, now: Callable[[], float],
                 resend: Callable[[CommandRecord], None], changed: Callable[[], None] = lambda: None,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.tracker, self.now, self.resend = tracker, now, resend
        self.changed = changed
        """Called after the operator acted on a command alarm (the window takes it into the event log)."""
        self.table = QtWidgets.QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.verticalHeader().setVisible(False)
        self.table.setWordWrap(False)
        self.resend_button = QtWidgets.QPushButton("Resend selected")
        self.resend_button.setToolTip("send the selected command again, as a new command (a new sequence "
                                      "number)")
        self.resend_button.clicked.connect(self.resend_selected)
        self.export_button = QtWidgets.QPushButton("Export command log CSV...")
        self.export_button.clicked.connect(self._export_dialog)
        self.export_status = QtWidgets.QLabel("")
        self.alarm_table = QtWidgets.QTableWidget(0, len(ALARM_COLUMNS))
        self.alarm_table.setHorizontalHeaderLabels(ALARM_COLUMNS)
        self.alarm_table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        self.alarm_table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.alarm_table.verticalHeader().setVisible(False)
        for table in (self.table, self.alarm_table):          # every column whole, none cut
            table.horizontalHeader().setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.ResizeToContents)
            table.horizontalHeader().setStretchLastSection(True)
        self.alarm_table.setMaximumHeight(110)
        alarms = AlarmBar(self.acknowledge_selected, self.acknowledge_all, self.shelve_selected,
                          self.unshelve_selected, label="command alarms")
        self.ack_button, self.ack_all_button = alarms.ack_button, alarms.ack_all_button
        self.shelve_button, self.shelve_minutes, self.unshelve_button = (
            alarms.shelve_button, alarms.shelve_minutes, alarms.unshelve_button)
        bar = QtWidgets.QHBoxLayout()
        for w in (self.resend_button, self.export_button, self.export_status):
            bar.addWidget(w)
        bar.addStretch(1)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addLayout(alarms.layout)
        layout.addWidget(self.alarm_table)
        layout.addWidget(self.table, 1)
        layout.addLayout(bar)
        self.alarm_keys: list[tuple[str, int]] = []
        self._shown: list[tuple[str, ...]] = []

    # --- the command alarms -------------------------------------------------------------------
    def _selected_alarms(self) -> list[tuple[str, int]]:
        rows = sorted({i.row() for i in self.alarm_table.selectedIndexes()})
        return [self.alarm_keys[r] for r in rows if r < len(self.alarm_keys)]

    def select_alarm(self, level: int) -> None:
        """Select a command alarm's row by its level (NO_REPLY, NOT_DONE)."""
        self.alarm_table.clearSelection()
        for row, key in enumerate(self.alarm_keys):
            if key[1] == level:
                self.alarm_table.selectRow(row)

    def acknowledge_selected(self) -> None:
        """Acknowledge the selected command alarms (a ground alarm: nothing goes up to the rover)."""
        for key in self._selected_alarms():
            self.tracker.alarms.acknowledge(key, self.now())
        self.refresh()
        self.changed()

    def acknowledge_all(self) -> None:
        """Acknowledge every command alarm."""
        self.tracker.alarms.acknowledge_all(self.now())
        self.refresh()
        self.changed()

    def shelve_selected(self) -> None:
        """Shelve the selected command alarms for the set minutes."""
        for key in self._selected_alarms():
            self.tracker.alarms.shelve(key, self.shelve_minutes.value() * 60.0, self.now())
        self.refresh()
        self.changed()

    def unshelve_selected(self) -> None:
        """Take the selected command alarms off the shelf."""
        for key in self._selected_alarms():
            self.tracker.alarms.unshelve(key, self.now())
        self.refresh()
        self.changed()

    # --- the commands -------------------------------------------------------------------------
    def select(self, number: int) -> None:
        """Select a command's row by its number (1 is the session's first)."""
        self.table.clearSelection()
        if 0 < number <= self.table.rowCount():
            self.table.selectRow(number - 1)

    def resend_selected(self) -> None:
        """Send each selected command again, as a new command."""
        rows = sorted({i.row() for i in self.table.selectedIndexes()})
        for row in rows:
            if row < len(self.tracker.records):
                self.resend(self.tracker.records[row])

    def refresh(self) -> None:
        """Redraw both tables from the tracker (only the rows that changed; the commands' table only while
        the tab is on screen, or brought up to date when it comes on)."""
        self._refresh_alarms()
        if not self.isVisible():
            return
        records = self.tracker.records
        if len(records) < len(self._shown):
            self._shown = []
        self.table.setRowCount(len(records))
        for row, r in enumerate(records):
            s = r.stage_texts()
            name = r.name + "".join(f" {k}={v}" for k, v in r.values.items())
            cells = (str(r.number), name, str(r.cmd_seq), s["sent"], _t(r.sent_t_s), s["received"],
                     s["accepted"], s["done"], r.outcome.upper())
            if row < len(self._shown) and self._shown[row] == cells:
                continue
            if row < len(self._shown):
                self._shown[row] = cells
            else:
                self._shown.append(cells)
            result = self._fill(self.table, row, cells)
            colour = RESULT_COLOURS.get(r.outcome)
            result.setBackground(QtGui.QColor(colour) if colour else QtGui.QBrush())
            result.setForeground(QtGui.QColor("white" if colour else "black"))

    @staticmethod
    def _fill(table: QtWidgets.QTableWidget, row: int, cells: tuple[str, ...]) -> QtWidgets.QTableWidgetItem:
        """Set a row's texts (items made where missing); returns its last item."""
        item = QtWidgets.QTableWidgetItem()
        for col, text in enumerate(cells):
            got = table.item(row, col)
            if got is None:
                got = QtWidgets.QTableWidgetItem()
                table.setItem(row, col, got)
            got.setText(text)
            item = got
        return item

    def showEvent(self, event: QtGui.QShowEvent) -> None:  # noqa: N802 (Qt's name)
        """Brought on screen: bring the tables up to date."""
        super().showEvent(event)
        self.refresh()

    def _refresh_alarms(self) -> None:
        m = self.tracker.alarms
        alarms = m.shown()
        selected = set(self._selected_alarms())
        self.alarm_table.setRowCount(len(alarms))
        for row, a in enumerate(alarms):
            note = self._note(a.key)
            cells = (m.name_of(a.level), a.state_text(), f"{a.value:.0f}: {note}", f"{a.threshold:g}",
                     str(a.count))
            self._fill(self.alarm_table, row, cells)
            first = self.alarm_table.item(row, 0)
            assert first is not None
            first.setBackground(QtGui.QColor(LEVEL_COLOURS.get(a.level, "#888888")))
            first.setForeground(QtGui.QColor("white"))
        keys = [a.key for a in alarms]
        if keys != self.alarm_keys:
            self.alarm_keys = keys
            for row, key in enumerate(keys):
                if key in selected:
                    self.alarm_table.selectRow(row)

    def _note(self, key: tuple[str, int]) -> str:
        """The commands behind an alarm (its latest raise's note, or the open ones now)."""
        open_ = self.tracker.open_no_reply() if key[1] == 2 else self.tracker.open_not_done()
        return ", ".join(f"#{r.number} {r.name}" for r in open_[-3:]) or "none now"

    # --- export -------------------------------------------------------------------------------
    def save(self, path: Path) -> bool:
        """Write the command log as CSV; what was written, or why not, is said beside the button."""
        try:
            Path(path).write_text(log_csv(self.tracker.records), encoding="utf-8")
        except OSError as exc:
            self.export_status.setText(f"not exported: {path}: {exc.strerror or exc}")
            self.export_status.setStyleSheet("color:#c0392b; font-weight:bold")
            return False
        self.export_status.setText(f"exported {len(self.tracker.records)} commands to {path}")
        self.export_status.setStyleSheet("")
        return True

    def _export_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Export command log", "commands.csv",
                                                        "CSV (*.csv)")
        if path:
            self.save(Path(path))
