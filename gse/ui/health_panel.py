"""Device health: each device (LRF, AMU, CAN adapter, the wheel motors) with its state, how long ago it
delivered data and its error counters; the faults the onboard reported; wheels held, scanning on or
off, the plan's phase; and the last command (its UTC) with the rover's reply (its onboard time and
UTC). The panel is on the Live tab; what must never be missed (a silent device, wheels held, scanning
off, a refused command) is on the window's status line too, always in view (``essentials``).

The ages come from the rover's status packet (its heartbeat, 1 Hz of the onboard's clock): the age the
onboard measured when it sent it, plus the time since the packet came, so an age keeps growing while the
rover is quiet. The counters come from its device_health packet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from PySide6 import QtCore, QtGui, QtWidgets

from estimator.protocols.telemetry import PHASES
from gse.models.alarm_history import utc_text
from gse.models.commands import CommandTracker
from gse.models.ground import GroundModel
from gse.models.onboard_utc import utc_of

SILENT_AFTER_S = 1.0
"""A device that delivered nothing for longer than this is shown SILENT (its data come 20-100 times a
second while it works)."""
ROWS = ("state", "last data", "errors", "reopened")
"""The table's rows; its columns are the devices."""
STATE_COLOURS = {"OK": "#2e8b57", "SILENT": "#c0392b", "NO DATA": "#7f8c8d", "OFF": "#d4ac0d",
                 "HELD": "#e67e22", "UNREAD": "#8e44ad"}


@dataclass(frozen=True)
class DeviceRow:
    """One device as the panel shows it."""

    device: str
    state: str
    age_s: float
    errors: str
    reopened: str = ""

    def cells(self) -> tuple[str, str, str, str, str]:
        """The row's texts."""
        age = "never" if not math.isfinite(self.age_s) else f"{self.age_s:.1f} s ago"
        return (self.device, self.state, age, self.errors, self.reopened)


def _age(status: dict[str, Any], name: str, now_s: float) -> float:
    """A device's age now: the onboard's at sending, plus the time since the status packet came."""
    value = float(status.get(f"{name}_age_s", math.nan))
    if not math.isfinite(value):
        return math.nan
    return value + max(0.0, now_s - float(status["rx_s"]))


def _state(age_s: float, st: dict[str, Any] | None = None, name: str = "") -> str:
    """OK, SILENT, NO DATA, or UNREAD: when the status was sent, the onboard had not read its ports since
    the device was last heard (one pass of its main loop took that long: a busy onboard, not a silent
    device)."""
    if not math.isfinite(age_s):
        return "NO DATA"
    if age_s <= SILENT_AFTER_S:
        return "OK"
    busy = float(st.get("busy_s", 0.0)) if st else 0.0
    sent = [float(st.get(f"{n}_age_s", math.nan)) for n in names_of(name)] if st else []
    if busy > SILENT_AFTER_S and sent and all(math.isfinite(a) and busy >= a - 0.5 for a in sent):
        return "UNREAD"
    return "SILENT"


def names_of(device: str) -> tuple[str, ...]:
    """The status packet's age fields behind a row (the CAN adapter's: the AMU's and the motors')."""
    return ("amu", "motors") if device == "can" else (device,)


def device_rows(ground: GroundModel, now_s: float) -> list[DeviceRow]:
    """The devices' rows from the latest status and device_health packets (empty before either)."""
    st, h = ground.status, ground.health
    if not st and not h:
        return []
    lrf, amu, motors = (_age(st, n, now_s) if st else math.nan for n in ("lrf", "amu", "motors"))
    can = min((a for a in (amu, motors) if math.isfinite(a)), default=math.nan)
    lines = ground.store.rover["lines"].last()
    lost = int(lines["lost"]) if lines is not None and math.isfinite(lines["lost"]) else 0
    lrf_state = _state(lrf, st, "lrf")
    if st and not st.get("scanning", 1):
        lrf_state = "OFF"
    motor_state = _state(motors, st, "motors")
    if st and st.get("wheels_stopped") and motor_state == "OK":
        motor_state = "HELD"
    g = h.get
    return [
        DeviceRow("LRF", lrf_state, lrf, f"checksum {g('lrf_checksum_errors', 0)}, lost {lost}",
                  str(g("lrf_reconnects", 0))),
        DeviceRow("AMU", _state(amu, st, "amu"), amu, f"samples {g('samples', 0)}"),
        DeviceRow("CAN adapter", _state(can, st, "can"), can, f"bad {g('can_bad_frames', 0)} of "
                  f"{g('can_frames', 0)}", str(g("can_reconnects", 0))),
        DeviceRow("wheel motors", motor_state, motors, f"device errors {g('device_errors', 0)}"),
    ]


def switches_text(ground: GroundModel, now_s: float) -> str:
    """Phase, wheels, scanning, how busy the onboard is, and the faults it reported."""
    st, h = ground.status, ground.health
    if not st and not h:
        return "no status from the rover yet"
    parts = []
    if st:
        phase = PHASES.get(int(st.get("phase", 0)), f"phase {st.get('phase')}")
        held = "WHEELS HELD (stop_wheels)" if st.get("wheels_stopped") else "wheels: free"
        parts += [f"phase: {phase}", held, "scanning: ON" if st.get("scanning") else "SCANNING OFF"]
        busy = float(st.get("busy_s", 0.0))
        if math.isfinite(busy) and busy > SILENT_AFTER_S:
            parts.append(f"onboard busy {busy:.1f} s in one pass")
    if h:
        faults = int(h.get("faults", 0))
        parts.append(f"faults: {faults}" + (f" (last: {h.get('last_fault')})" if faults else ""))
    return " | ".join(parts)


def last_command_text(ground: GroundModel, commands: CommandTracker | None = None) -> str:
    """The last command sent, with its UTC, and the rover's reply to it with its onboard time and UTC (or
    that none came yet). The UTCs are the command log's (``commands``: when it left, when the reply came);
    a reply it does not hold (a replayed recording's) gets the UTC of its onboard time
    (gse.models.onboard_utc)."""
    log = ground.commands
    if not log.sent:
        if log.replies:
            r = log.replies[-1]
            return f"last reply: {r['command']} seq {r['cmd_seq']} {_verdict(r, _reply_utc(ground, r))}"
        return "last command: none sent"
    sent = log.sent[-1]
    reply = next((r for r in reversed(log.replies) if r["cmd_seq"] == sent["cmd_seq"]), None)
    record = commands.by_seq(int(sent["cmd_seq"])) if commands is not None else None
    values = {k: v for k, v in sent.items() if k not in ("command", "cmd_seq")}
    head = f"last command: {sent['command']}{' ' + str(values) if values else ''} seq {sent['cmd_seq']}"
    if record is not None and record.sent_utc:
        head += f", sent {record.sent_utc}"
    if reply is None:
        return f"{head}: no reply yet"
    utc = record.reply_utc if record is not None and record.reply_utc else _reply_utc(ground, reply)
    return f"{head}: {_verdict(reply, utc)}"


def _reply_utc(ground: GroundModel, reply: dict[str, Any]) -> str:
    """The UTC of a reply's onboard time ('' before the mapping is known)."""
    return utc_text(utc_of(ground, float(reply["t_s"])))


def essentials(ground: GroundModel, now_s: float) -> str:
    """What must never be missed, for the status line (always in view): silent devices, wheels held,
    scanning off, the plan's phase and a refused last command ('' before any status)."""
    st = ground.status
    parts = []
    if st:
        parts.append(PHASES.get(int(st.get("phase", 0)), f"phase {st.get('phase')}"))
        parts += ["WHEELS HELD"] * bool(st.get("wheels_stopped"))
        parts += ["SCANNING OFF"] * (not st.get("scanning", 1))
    silent = [r.device for r in device_rows(ground, now_s) if r.state == "SILENT"]
    if silent:
        parts.append("SILENT: " + ", ".join(silent))
    log = ground.commands
    if log.sent:
        reply = next((r for r in reversed(log.replies) if r["cmd_seq"] == log.sent[-1]["cmd_seq"]), None)
        if reply is not None and not reply["accepted"]:
            parts.append(f"{log.sent[-1]['command']} REJECTED ({reply['reason']})")
    return "".join(f" | {p}" for p in parts)


def _verdict(reply: dict[str, Any], utc: str = "") -> str:
    """ACCEPTED or REJECTED with the reason, then when: the reply's onboard time and its UTC."""
    when = f"onboard t={reply['t_s']:.2f} s" + (f", UTC {utc}" if utc else "")
    if reply["accepted"]:
        return f"ACCEPTED ({when})"
    return f"REJECTED ({reply['reason']}: {reply['detail']}; {when})"


class HealthPanel(QtWidgets.QWidget):
    """The devices' table (a column each: state, last data, errors), under it the switches, the faults and
    the last command."""

    def __init__(self, commands: CommandTracker | None = None,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.commands = commands
        """The window's command log: the last command's send and reply UTC."""
        self.table = QtWidgets.QTableWidget(len(ROWS), 0)
        self.table.setVerticalHeaderLabels(ROWS)
        self.table.verticalHeader().setDefaultSectionSize(18)
        self.table.horizontalHeader().setFixedHeight(20)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.horizontalHeader().setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.Stretch)
        self.table.setVerticalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.table.setFixedHeight(20 + 18 * len(ROWS) + 4)
        self.switches = QtWidgets.QLabel("no status from the rover yet")
        self.switches.setWordWrap(True)
        self.command = QtWidgets.QLabel("last command: none sent")
        self.command.setWordWrap(True)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        for w in (self.table, self.switches, self.command):
            layout.addWidget(w)
        self._shown: list[tuple[str, ...]] = []

    def refresh(self, ground: GroundModel, now_s: float) -> None:
        """Redraw from the ground model at the operator's time now_s."""
        rows: list[tuple[str, ...]] = [r.cells() for r in device_rows(ground, now_s)]
        if rows != self._shown:
            self._fill(rows)
        text = switches_text(ground, now_s)
        if text != self.switches.text():
            self.switches.setText(text)
            held = bool(ground.status.get("wheels_stopped"))
            self.switches.setStyleSheet("background:#e67e22; color:white; font-weight:bold; padding:3px"
                                        if held else "padding:3px")
        command = last_command_text(ground, self.commands)
        if command != self.command.text():
            self.command.setText(command)

    def _fill(self, rows: list[tuple[str, ...]]) -> None:
        self.table.setColumnCount(len(rows))
        self.table.setHorizontalHeaderLabels([cells[0] for cells in rows])
        for c, cells in enumerate(rows):
            for r, text in enumerate(cells[1:]):
                item = self.table.item(r, c)
                if item is None:
                    item = QtWidgets.QTableWidgetItem()
                    self.table.setItem(r, c, item)
                item.setText(text)
                if r == 0:
                    item.setBackground(QtGui.QColor(STATE_COLOURS.get(text, "#888888")))
                    item.setForeground(QtGui.QColor("white"))
        self._shown = rows

    def text(self) -> str:
        """Everything the panel shows, one line per device then the switches and the command (tests, logs)."""
        lines = [" | ".join(cells) for cells in self._shown]
        return "\n".join([*lines, self.switches.text(), self.command.text()])
