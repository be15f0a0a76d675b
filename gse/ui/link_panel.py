"""The link panel: packets received and rejected by kind, the reasons, commands up and the rover's replies."""

from __future__ import annotations

from collections.abc import Callable

from PySide6 import QtWidgets

from gse.models.ground import GroundModel

COMMAND_BUTTONS: tuple[tuple[str, str, dict[str, int]], ...] = (
    ("Stop wheels", "stop_wheels", {}), ("Resume", "resume", {}),
    ("Scanning on", "set_scanning", {"on": 1}), ("Scanning off", "set_scanning", {"on": 0}),
    ("New reference scan", "new_reference", {}))

COUNT_COLUMNS = ("kind", "received", "rejected", "missing (sequence count)")


class LinkPanel(QtWidgets.QWidget):
    """Counters and commands; ``send(name, **values)`` sends a command up."""

    def __init__(self, send: Callable[..., None], uplink_enabled: bool,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.counts = QtWidgets.QTableWidget(0, len(COUNT_COLUMNS))
        self.counts.setHorizontalHeaderLabels(COUNT_COLUMNS)
        self.counts.horizontalHeader().setSectionResizeMode(0, QtWidgets.QHeaderView.ResizeMode.Stretch)
        self.reasons = QtWidgets.QLabel("")
        self.reasons.setWordWrap(True)
        self.replies = QtWidgets.QPlainTextEdit()
        self.replies.setReadOnly(True)
        self.replies.setMaximumBlockCount(500)
        buttons = QtWidgets.QHBoxLayout()
        self.buttons = {}
        for label, name, values in COMMAND_BUTTONS:
            b = QtWidgets.QPushButton(label)
            b.setEnabled(uplink_enabled)
            b.clicked.connect(lambda _=False, n=name, v=values: send(n, **v))
            buttons.addWidget(b)
            self.buttons[label] = b
        no_key = "no command key (give --key-file or set ROVER_COMMAND_KEY)"
        self.uplink = QtWidgets.QLabel("uplink: " + ("ready (HMAC-SHA256)" if uplink_enabled else no_key))
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.counts, 2)
        layout.addWidget(self.reasons)
        layout.addWidget(self.uplink)
        layout.addLayout(buttons)
        layout.addWidget(self.replies, 1)
        self._replies = 0

    def refresh(self, ground: GroundModel) -> None:
        """Redraw the counters and append new replies."""
        c = ground.counters
        kinds = sorted(set(c.received) | set(c.rejected))
        self.counts.setRowCount(len(kinds))
        for r, kind in enumerate(kinds):
            row = (kind, *(str(n.get(kind, 0)) for n in (c.received, c.rejected, c.missing)))
            for col, text in enumerate(row):
                item = self.counts.item(r, col)
                if item is None:
                    item = QtWidgets.QTableWidgetItem()
                    self.counts.setItem(r, col, item)
                item.setText(text)
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(c.reasons.items())) or "none"
        latest = f"\nlatest: {c.last_error}" if c.last_error else ""
        dropped = f"\ndropped unread by this tool, which fell behind: {c.dropped} datagrams" * bool(c.dropped)
        self.reasons.setText(f"rejected by reason: {reasons}{latest}{dropped}")
        for reply in ground.commands.replies[self._replies:]:
            verdict = "ACCEPTED" if reply["accepted"] else f"REJECTED ({reply['reason']}: {reply['detail']})"
            self.replies.appendPlainText(f"t={reply['t_s']:.2f} s {reply['command']} seq {reply['cmd_seq']}: "
                                         f"{verdict}; rejected so far {reply['rejected_total']}")
        self._replies = len(ground.commands.replies)

    def forget_replies(self) -> None:
        """Empty the command log (a replay sought back: the replies are shown again as they come)."""
        self.replies.clear()
        self._replies = 0

    def set_uplink(self, enabled: bool, where: str) -> None:
        """Commands on (or off), and to where."""
        for button in self.buttons.values():
            button.setEnabled(enabled)
        self.uplink.setText(f"uplink: {'ready (HMAC-SHA256) to ' if enabled else 'off: '}{where}")

    def note(self, text: str) -> None:
        """A line in the command log (what was sent, or why not)."""
        self.replies.appendPlainText(text)
