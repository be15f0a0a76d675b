"""The scenarios panel: the scenarios ``rover-bench list`` knows, a run through ``rover-bench run`` in a
subprocess (its telemetry comes in live on the downlink), each criterion with its text, measured
value and pass/fail, the verdict, earlier results, and two runs side by side."""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

from estimator.errors import ConfigError
from gse.models.ground import ScenarioLive
from gse.models.results import ScenarioResult, compare, load_result

CRITERIA_COLUMNS = ("criterion", "measured", "result")
COMPARE_COLUMNS = ("criterion", "A measured", "A", "B measured", "B", "B - A")


def rover_bench() -> str:
    """The rover-bench console script beside this Python, else the one on PATH."""
    here = Path(sys.executable).with_name("rover-bench")
    return str(here) if here.exists() else (shutil.which("rover-bench") or "rover-bench")


def _cell(text: str, passed: bool | None = None) -> QtWidgets.QTableWidgetItem:
    item = QtWidgets.QTableWidgetItem(text)
    if passed is not None:
        item.setBackground(QtGui.QColor("#c8f0c8" if passed else "#f5c6c6"))
    return item


def _value(v: float | None) -> str:
    return "" if v is None else f"{v:.6g}"


class ScenariosPanel(QtWidgets.QWidget):
    """List, run, show, open and compare scenario results."""

    def __init__(self, out_root: Path | None = None, run_args: tuple[str, ...] = (),
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.out_root = Path(out_root or tempfile.gettempdir()) / "rover-gse-runs"
        self.run_args = tuple(run_args)
        self.scenarios = QtWidgets.QListWidget()
        self.list_button = QtWidgets.QPushButton("Refresh list")
        self.run_button = QtWidgets.QPushButton("Run")
        self.open_button = QtWidgets.QPushButton("Open result...")
        self.compare_button = QtWidgets.QPushButton("Compare with...")
        self.verdict = QtWidgets.QLabel("no result")
        self.verdict.setStyleSheet("font-size:18px; font-weight:bold")
        self.criteria = QtWidgets.QTableWidget(0, len(CRITERIA_COLUMNS))
        self.criteria.setHorizontalHeaderLabels(CRITERIA_COLUMNS)
        self.comparison = QtWidgets.QTableWidget(0, len(COMPARE_COLUMNS))
        self.comparison.setHorizontalHeaderLabels(COMPARE_COLUMNS)
        for t in (self.criteria, self.comparison):
            t.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
            t.horizontalHeader().setSectionResizeMode(0, QtWidgets.QHeaderView.ResizeMode.Stretch)
        self.log = QtWidgets.QPlainTextEdit()
        self.log.setReadOnly(True)
        self.log.setMaximumBlockCount(2000)
        left = QtWidgets.QVBoxLayout()
        for w in (self.scenarios, self.list_button, self.run_button, self.open_button, self.compare_button):
            left.addWidget(w)
        right = QtWidgets.QVBoxLayout()
        for shown, stretch in ((self.verdict, 0), (self.criteria, 2), (self.comparison, 1), (self.log, 1)):
            right.addWidget(shown, stretch)
        layout = QtWidgets.QHBoxLayout(self)
        layout.addLayout(left, 1)
        layout.addLayout(right, 3)
        self.list_button.clicked.connect(self.list_scenarios)
        self.run_button.clicked.connect(lambda: self.run_selected())
        self.open_button.clicked.connect(self._open_dialog)
        self.compare_button.clicked.connect(self._compare_dialog)
        self.process: QtCore.QProcess | None = None
        self.lister: QtCore.QProcess | None = None
        self.result: ScenarioResult | None = None
        self.run_dir: Path | None = None

    # --- listing and running ------------------------------------------------------------------
    def list_scenarios(self) -> None:
        """Ask ``rover-bench list`` (asynchronously) and fill the list."""
        self.lister = QtCore.QProcess(self)
        self.lister.finished.connect(self._listed)
        self.lister.start(rover_bench(), ["list"])

    def _listed(self, *_args: object) -> None:
        if self.lister is None:
            return
        text = bytes(self.lister.readAllStandardOutput().data()).decode("utf-8", "replace")
        self.scenarios.clear()
        for line in text.splitlines():
            name, _, description = line.strip().partition(" ")
            if name:
                item = QtWidgets.QListWidgetItem(name)
                item.setToolTip(description.strip())
                self.scenarios.addItem(item)
        if self.scenarios.count():
            self.scenarios.setCurrentRow(0)

    def run_selected(self, name: str | None = None, extra: tuple[str, ...] = ()) -> Path | None:
        """Start ``rover-bench run NAME --out DIR`` (one at a time); returns DIR."""
        if self.process is not None and self.process.state() != QtCore.QProcess.ProcessState.NotRunning:
            self.log.appendPlainText("a run is in progress; wait for it to end")
            return None
        item = self.scenarios.currentItem()
        name = name or (item.text() if item else None)
        if not name:
            self.log.appendPlainText("select a scenario first (Refresh list)")
            return None
        self.out_root.mkdir(parents=True, exist_ok=True)
        self.run_dir = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=self.out_root))
        args = ["run", name, "--out", str(self.run_dir), *self.run_args, *extra]
        self.log.appendPlainText(f"$ rover-bench {' '.join(args)}")
        self.verdict.setText(f"{name}: running...")
        self.criteria.setRowCount(0)
        self.process = QtCore.QProcess(self)
        self.process.setProcessChannelMode(QtCore.QProcess.ProcessChannelMode.MergedChannels)
        self.process.readyReadStandardOutput.connect(self._output)
        self.process.finished.connect(self._finished)
        self.process.start(rover_bench(), args)
        return self.run_dir

    def _output(self) -> None:
        if self.process is None:
            return
        text = bytes(self.process.readAllStandardOutput().data()).decode("utf-8", "replace")
        self.log.appendPlainText(text.rstrip())

    def _finished(self, code: int, _status: object) -> None:
        self._output()
        self.log.appendPlainText(f"rover-bench exited with {code}")
        result = self.run_dir / "result.json" if self.run_dir else None
        if result is not None and result.exists():
            self.show_result(self.open_result(result))
        else:
            self.verdict.setText(f"run ended with exit code {code} and no result.json")

    def stop(self) -> None:
        """End a run in progress (the process this panel started) and wait for it."""
        for proc in (self.process, self.lister):
            if proc is not None and proc.state() != QtCore.QProcess.ProcessState.NotRunning:
                proc.terminate()
                if not proc.waitForFinished(10_000):
                    proc.kill()
                    proc.waitForFinished(5_000)

    # --- results ------------------------------------------------------------------------------
    def open_result(self, path: Path) -> ScenarioResult | None:
        """Load a result.json / JUnit XML; a bad file is reported in the log, not raised."""
        try:
            self.result = load_result(Path(path))
        except ConfigError as exc:
            self.log.appendPlainText(f"cannot open result: {exc}")
            self.verdict.setText("cannot open result (see log)")
            return None
        return self.result

    def show_result(self, result: ScenarioResult | None) -> None:
        """Fill the criteria table and the verdict from a result file."""
        if result is None:
            return
        self.verdict.setText(f"{result.scenario}: {result.verdict}  (seed {result.seed}, mode {result.mode})"
                             + (f"  error: {result.error}" if result.error else ""))
        self.verdict.setStyleSheet("font-size:18px; font-weight:bold; color:"
                                   + ("#2e8b57" if result.passed else "#c0392b"))
        rows = [(c.text, _value(c.value), c.passed) for c in result.criteria]
        self._fill_criteria(rows)

    def forget_live(self) -> None:
        """Drop what the bench's packets showed (a replay sought back: they are shown again as they come)."""
        if self._live_shown:
            self.verdict.setText("no result")
            self.criteria.setRowCount(0)
            self._live_shown = False

    _live_shown = False

    def show_live(self, live: ScenarioLive) -> None:
        """Show the bench's progress, criteria and verdict as they come in on the downlink."""
        self._live_shown = self._live_shown or bool(live.scenario or live.criteria)
        if live.verdict is not None:
            v = live.verdict
            self.verdict.setText(f"{v['scenario']}: {'PASS' if v['passed'] else 'FAIL'}  "
                                 f"({v['criteria'] - v['failed']}/{v['criteria']} criteria passed) [bench]")
        elif live.scenario:
            self.verdict.setText(f"{live.scenario}: {live.state} "
                                 f"{live.elapsed_s:.0f}/{live.duration_s:.0f} s [bench]")
        if live.criteria:
            rows = [(c["text"], _value(c["measured"]), c["passed"]) for _, c in sorted(live.criteria.items())]
            self._fill_criteria(rows)

    def _fill_criteria(self, rows: list[tuple[str, str, bool]]) -> None:
        self.criteria.setRowCount(len(rows))
        for r, (text, value, passed) in enumerate(rows):
            self.criteria.setItem(r, 0, _cell(text))
            self.criteria.setItem(r, 1, _cell(value))
            self.criteria.setItem(r, 2, _cell("PASS" if passed else "FAIL", passed))

    def show_comparison(self, a: ScenarioResult, b: ScenarioResult) -> None:
        """The two runs' criteria side by side."""
        rows = compare(a, b)
        self.comparison.setRowCount(len(rows))
        for r, row in enumerate(rows):
            cells = [_cell(row.text)]
            for c in (row.a, row.b):
                cells += [_cell("" if c is None else _value(c.value)),
                          _cell("-" if c is None else ("PASS" if c.passed else "FAIL"),
                                None if c is None else c.passed)]
            cells.append(_cell(_value(row.delta)))
            for col, item in enumerate(cells):
                self.comparison.setItem(r, col, item)
        self.log.appendPlainText(f"comparing A={a.source} ({a.verdict}) with B={b.source} ({b.verdict})")

    def _open_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "Open result", "", "Results (*.json *.xml)")
        if path:
            self.show_result(self.open_result(Path(path)))

    def _compare_dialog(self) -> None:
        if self.result is None:
            self.log.appendPlainText("open a result first, then compare it with another")
            return
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "Compare with", "", "Results (*.json *.xml)")
        if path:
            a = self.result
            b = self.open_result(Path(path))
            self.result = a
            if b is not None:
                self.show_comparison(a, b)
