"""Replay into the same displays: play/pause, seek and speed (a bar under the window), or headless."""

from __future__ import annotations

import bisect
import time

from PySide6 import QtCore, QtWidgets

from gse.link.replay import PLAYED_TOPICS, SPEEDS, Player
from gse.ui.window import MainWindow


def recorded_utc(window: MainWindow, player: Player) -> None:
    """The window's UTC follows the play clock: the recording's capture time (its log times are UTC)."""
    t0_s = next((m.log_time_ns for m in player.recording.messages if m.topic in PLAYED_TOPICS), 0) / 1e9
    window.utc = lambda: t0_s + window.clock()
    window.replaying_archive(bool(player.event_data))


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
        recorded_utc(window, player)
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
        """Jump to play time t_s: the displays are rebuilt from the start up to it, each packet at its own
        recorded time (STALE, and the history's stale and fresh, are judged on recorded time: a seek past
        a quiet stretch shows STALE, as the play through it did)."""
        self.main.reset()
        feed_at_recorded_times(self.main, self.player.times_s, self.player.seek(t_s), self.player)
        self.main.clock = lambda: self.player.clock_s
        self.main.ground.tick()
        self.main.redraw()

    def step(self) -> None:
        """Deliver the packets now due."""
        now = time.monotonic()
        for data in self.player.advance(now - self._last):
            self.main.feed(data)
        for event in self.player.events_due():
            self.main.replay_event(event)
        self._last = now
        if not self.slider.isSliderDown():
            self.slider.setValue(int(self.player.clock_s * 10))
        state = "end" if self.player.finished else ("paused" if self.player.paused else "playing")
        self.position.setText(f"{self.player.clock_s:.1f} / {self.player.duration_s:.1f} s, {state}")


def feed_at_recorded_times(window: MainWindow, times_s: list[float], datagrams: list[bytes],
                           player: Player | None = None) -> None:
    """Feed datagrams with the operator's clock at each one's recorded time, ticked before each (the
    stale flag rises in a quiet stretch and falls at the next packet, as it did live); a session archive's
    recorded events (``player``'s) in between, each at its own time."""
    clock = {"t": 0.0}
    window.clock = lambda: clock["t"]
    events = list(zip(player.event_times_s, player.event_data, strict=True)) if player is not None else []
    next_event = 0
    for t_s, data in zip(times_s, datagrams, strict=False):
        while next_event < len(events) and events[next_event][0] < t_s:
            clock["t"] = max(clock["t"], events[next_event][0])
            window.replay_event(events[next_event][1])
            next_event += 1
        clock["t"] = t_s
        window.ground.tick()
        window.feed(data)
    end = times_s[len(datagrams) - 1] if datagrams else 0.0
    end = max(end, player.clock_s) if player is not None else end
    while next_event < len(events) and events[next_event][0] <= end:
        window.replay_event(events[next_event][1])
        next_event += 1
    if player is not None:
        player.event_pos = next_event


def play_headless(window: MainWindow, player: Player, seek_s: float | None = None,
                  speed: float | None = None) -> None:
    """Play the recording into the window, to its end or to play time ``seek_s``: as fast as it goes (the
    operator's clock follows each packet's recorded time), or paced at ``speed`` x recorded time with the
    event loop running (the redraws happen as they would live)."""
    if player.damaged:
        window.show_damage(damage_text(player))
    recorded_utc(window, player)
    end_s = player.duration_s if seek_s is None else min(max(0.0, seek_s), player.duration_s)
    if speed is None:
        n = bisect.bisect_right(player.times_s, end_s)
        player.seek(end_s)
        feed_at_recorded_times(window, player.times_s[:n], player.data[:n], player)
    else:
        _play_paced(window, player, end_s, speed)
    window.clock = lambda: player.clock_s
    window.ground.tick()
    window.terrain.forget()              # the moment shown whole: the terrain too, whatever its period
    window.redraw()


def _play_paced(window: MainWindow, player: Player, end_s: float, speed: float) -> None:
    """Advance the play clock with the wall clock x speed up to end_s, feeding what is due."""
    player.set_speed(speed)
    window.clock = lambda: player.clock_s
    app = QtCore.QCoreApplication.instance()
    last = time.monotonic()
    while end_s - player.clock_s > 1e-9:
        now = time.monotonic()
        step_s, last = min(now - last, (end_s - player.clock_s) / speed), now
        for data in player.advance(step_s):
            window.feed(data)
        for event in player.events_due():
            window.replay_event(event)
        if app is not None:
            app.processEvents()
        time.sleep(0.005)
    player.clock_s = end_s
