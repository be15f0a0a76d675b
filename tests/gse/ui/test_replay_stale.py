"""STALE in a replay is judged on recorded time: a seek past a quiet stretch shows STALE (as playing
through it did), a seek into a busy stretch does not, and the history has the quiet stretch either way."""

import pytest

from estimator.protocols.recording import TELEMETRY
from estimator.protocols.telemetry.examples import pkt
from gse.link.replay import Player
from gse.ui.replay import ReplayController
from tests.gse.recordings import write_recording


@pytest.fixture
def replay(open_window, tmp_path):
    # 5 s of 20 Hz state, 5 s of silence (the rover went quiet), 5 s of state again
    items = [(10.0 + i / 20, TELEMETRY, pkt("estimator_state", 10.0 + i / 20, seq=i, line_index=i, slip=0.1))
             for i in range(100)]
    items += [(20.0 + i / 20, TELEMETRY, pkt("estimator_state", 20.0 + i / 20, seq=100 + i,
                                             line_index=100 + i, slip=0.1)) for i in range(100)]
    window = open_window(size=(1000, 700), stale_after_s=1.5)
    controller = ReplayController(window, Player.open(write_recording(tmp_path / "r.mcap", items)))
    controller.toggle()                                   # paused: only seeks move the clock
    return window, controller


def test_a_seek_into_the_quiet_stretch_shows_stale(replay):
    window, controller = replay
    controller.seek(8.0)                                  # 3 s after the last packet before the gap
    assert window.ground.alarms.stale
    assert window.risk.state.text() == "NONE  (STALE)" and "STALE" in window.status.text()
    controller.seek(12.0)                                 # 2 s into the second stretch: fresh
    assert not window.ground.alarms.stale
    events = [e.event for e in window.ground.alarms.history.entries]
    assert events == ["stale", "fresh"]                   # the quiet stretch, as it was played


def test_a_seek_into_a_busy_stretch_is_fresh(replay):
    window, controller = replay
    controller.seek(3.0)
    assert not window.ground.alarms.stale
    assert window.risk.state.text() == "NONE"
