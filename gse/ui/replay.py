"""Replay into the same displays: play/pause, seek and speed (a bar under the window), or headless."""

from __future__ import annotations

import time

from PySide6 import QtCore, QtWidgets

from gse.link.replay import SPEEDS, Player
from gse.ui.window import MainWindow


def damage_text(player: Player) -> str:
    """What the banner says about a damaged recording."""
    return (f"RECORDING DAMAGED: replayed up to the damage ({len(player.data)} packets); "
            f"{player.damage}")


class ReplayController(QtWidgets.QWidget):
    """Drives a window from a player on a timer; the window's operator clock is the play clock."""

    def __init__(self, window: MainWindow, player: Player, tick_ms: int = 20) -> None:
        super().__init__(window)
        self.main, self.player = window, player
        window.clock = lambda: self.player.clock_s
        self.play = QtWidgets.QPushButton("Pause")
        self.play.clicked.connect(self.toggle)
        self.speed = QtWidgets.QComboBox()
        self.speed.addItems([f"{s:g}x" for s in sorted({*SPEEDS, player.speed})])
        self.speed.setCurrentText(f"{player.speed:g}x")     # the speed asked for on the command line
        self.speed.currentTextChanged.connect(lambda t: self.player.set_speed(float(t[:-1])))
        self.slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.slider.setRange(0, max(1, int(player.duration_s * 10)))
        self.slider.sliderReleased.connect(lambda: self.seek(self.slider.value() / 10))
        self.position = QtWidgets.QLabel("")
        layout = QtWidgets.QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        for w in (QtWidgets.QLabel("replay"), self.play, self.speed, self.slider, self.position):
            layout.addWidget(w)
        window.bottom.addWidget(self)
        if player.damaged:
            window.show_damage(damage_text(player))
        self._last = time.monotonic()
        self.timer = QtCore.QTimer(self)
        self.timer.timeout.connect(self.step)
        self.timer.start(tick_ms)

    def toggle(self) -> None:
        """Pause or play."""
        self.player.paused = not self.player.paused
        self.play.setText("Play" if self.player.paused else "Pause")

    def seek(self, t_s: float) -> None:
        """Jump to play time t_s: the displays are rebuilt from the start up to it."""
        self.main.reset()
        for data in self.player.seek(t_s):
            self.main.feed(data)
        self.main.redraw()

    def step(self) -> None:
        """Deliver the packets now due."""
        now = time.monotonic()
        for data in self.player.advance(now - self._last):
            self.main.feed(data)
        self._last = now
        if not self.slider.isSliderDown():
            self.slider.setValue(int(self.player.clock_s * 10))
        state = "end" if self.player.finished else ("paused" if self.player.paused else "playing")
        self.position.setText(f"{self.player.clock_s:.1f} / {self.player.duration_s:.1f} s, {state}")


def play_headless(window: MainWindow, player: Player) -> None:
    """Feed the whole recording as fast as possible; the operator clock follows each packet's log time."""
    if player.damaged:
        window.show_damage(damage_text(player))
    clock = {"t": 0.0}
    window.clock = lambda: clock["t"]
    for t_s, data in zip(player.times_s, player.data, strict=True):
        clock["t"] = t_s
        window.feed(data)
        window.ground.tick()
    player.rest()
    window.redraw()
