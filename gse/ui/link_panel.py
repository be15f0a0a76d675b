"""The link panel: packets received and rejected by kind, the reasons, commands up and the rover's replies."""

from __future__ import annotations

import time
from collections.abc import Callable

from PySide6 import QtCore, QtWidgets

from gse.models.alarm_history import utc_text
from gse.models.ground import GroundModel

COMMAND_BUTTONS: tuple[tuple[str, str, dict[str, int]], ...] = (
    ("Stop wheels", "stop_wheels", {}), ("Resume", "resume", {}),
    ("Scanning on", "set_scanning", {"on": 1}), ("Scanning off", "set_scanning", {"on": 0}),
    ("New reference scan", "new_reference", {}))

COUNT_COLUMNS = ("kind", "received", "rejected", "missing (sequence count)")
CONFIRMED = ("stop_wheels", "new_reference")
"""Commands sent only on a second click (arm, then send): stopping the wheels, rebuilding the reference."""
ARMED_S = 5.0
"""An armed command button disarms itself after this long without the confirming click."""


class LinkPanel(QtWidgets.QWidget):
    """Counters and commands; ``send(name, **values)`` sends a command up."""

    def __init__(self, send: Callable[..., None], uplink_enabled: bool,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.counts = QtWidgets.QTableWidget(0, len(COUNT_COLUMNS))
        self.counts.setHorizontalHeaderLabels(COUNT_COLUMNS)
        self.counts.horizontalHeader().setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.ResizeToContents)
        self.counts.horizontalHeader().setStretchLastSection(True)  # every header whole at 1400 px
        self.reasons = QtWidgets.QLabel("")
        self.reasons.setWordWrap(True)
        self.replies = QtWidgets.QPlainTextEdit()
        self.replies.setReadOnly(True)
        self.replies.setMaximumBlockCount(500)
        buttons = QtWidgets.QHBoxLayout()
        self.buttons = {}
        self.send = send
        self.armed: str | None = None
        """The label of the button armed for its confirming click, if any."""
        self._disarm = QtCore.QTimer(self)
        self._disarm.setSingleShot(True)
        self._disarm.timeout.connect(self.disarm)
        for label, name, values in COMMAND_BUTTONS:
            b = QtWidgets.QPushButton(label)
            b.setEnabled(uplink_enabled)
            b.clicked.connect(lambda _=False, lb=label, n=name, v=values: self.clicked(lb, n, v))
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
        self.utc: Callable[[], float] = time.time
        """UTC now (epoch s) for the log's lines: the window's (the recording's capture time in replay)."""

    def clicked(self, label: str, name: str, values: dict[str, int]) -> None:
        """A command button: sent at once, or for stop_wheels and new_reference armed by the first click and
        sent by the second within ARMED_S."""
        if name in CONFIRMED and self.armed != label:
            self.disarm()
            self.armed = label
            button = self.buttons[label]
            button.setText(f"CONFIRM {label.lower()}")
            button.setStyleSheet("background:#c0392b; color:white; font-weight:bold")
            self.note(f"{name} armed: click again within {ARMED_S:g} s to send it")
            self._disarm.start(int(ARMED_S * 1000))
            return
        self.disarm()
        self.send(name, **values)

    def disarm(self) -> None:
        """Put an armed button back (its confirming click did not come)."""
        self._disarm.stop()
        if self.armed is not None:
            button = self.buttons[self.armed]
            button.setText(self.armed)
            button.setStyleSheet("")
            self.armed = None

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
            self.note(f"reply (onboard t={reply['t_s']:.2f} s) {reply['command']} seq {reply['cmd_seq']}: "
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
        """A line in the command log (what was sent, or why not), after its UTC."""
        self.replies.appendPlainText(f"{utc_text(self.utc())} {text}")
