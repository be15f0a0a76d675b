"""Replay: the player's clock (pause, seek, speed), and rover-gse headless on whole and damaged recordings."""

import json
import subprocess

import pytest

from estimator.errors import ConfigError
from gse.link.replay import Player
from tests.gse.recordings import synthetic_drive, write_recording
from tests.processes import script

GSE = script("rover-gse")


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return write_recording(tmp_path_factory.mktemp("rec") / "recording.mcap", synthetic_drive())


def test_player_pauses_seeks_and_changes_speed(recording):
    player = Player.open(recording)
    assert not player.damaged and player.duration_s == pytest.approx(12.0)
    first = player.advance(1.0)
    assert 0 < len(first) < len(player.data)
    player.paused = True
    assert player.advance(5.0) == [] and player.clock_s == pytest.approx(1.0)
    player.paused = False
    player.set_speed(4.0)
    player.advance(1.0)
    assert player.clock_s == pytest.approx(5.0)
    back = player.seek(2.0)
    assert player.pos == len(back) and player.clock_s == 2.0
    assert len(player.rest()) + len(back) == len(player.data) and player.finished
    with pytest.raises(ConfigError, match="replay speed"):
        player.set_speed(0)
    with pytest.raises(ConfigError, match="no such file"):
        Player.open(recording.with_name("missing.mcap"))


def run_gse(*args, timeout=120):
    return subprocess.run([GSE, *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"})


def test_headless_replay_writes_the_screenshot_and_the_summary(recording, tmp_path):
    png, summary = tmp_path / "shot.png", tmp_path / "summary.json"
    proc = run_gse("--replay", recording, "--screenshot", png, "--summary-json", summary)
    assert proc.returncode == 0, proc.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    s = json.loads(summary.read_text())
    expected = [(t, data) for t, topic, data in synthetic_drive() if data[:2] == b"\x09\x02"]   # apid 0x102
    assert [(a["name"], a["t_s"]) for a in s["alarms"]] == [
        ("caution", pytest.approx(expected[0][0])), ("warning", pytest.approx(expected[1][0])),
        ("stuck", pytest.approx(expected[2][0]))]
    assert [a["threshold"] for a in s["alarms"]] == pytest.approx([0.3, 0.5, 0.9])
    assert s["packets"]["received"]["estimator_state"] == 240 and s["packets"]["rejected_total"] == 0
    assert s["last_verdict"]["passed"] is True and s["damaged"] is False
    assert s["alarms"][2]["state"] == "unacknowledged"


def test_a_truncated_recording_replays_up_to_the_damage_and_says_so(recording, tmp_path):
    cut = tmp_path / "cut.mcap"
    data = recording.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    summary = tmp_path / "s.json"
    proc = run_gse("--replay", cut, "--summary-json", summary, "--screenshot", tmp_path / "cut.png")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(summary.read_text())
    assert s["damaged"] is True and s["recording"]["damage"]
    assert 0 < s["recording"]["packets_played"] < 773
    assert s["packets"]["received_total"] == s["recording"]["packets_played"]


def test_garbage_packets_are_counted_and_a_corrupted_recording_is_reported(tmp_path):
    items = synthetic_drive(duration_s=3.0)
    items.insert(5, (100.2, "/telemetry", b"\x0f\xff garbage that is no packet"))
    items.insert(9, (100.3, "/telemetry", items[0][2][:-4]))   # a cut estimator_state
    rec = write_recording(tmp_path / "r.mcap", items)
    proc = run_gse("--replay", rec, "--summary-json", tmp_path / "s.json")
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["packets"]["rejected"] == {"estimator_state": 1, "unknown apid 0x7FF": 1} and not s["damaged"]
    raw = bytearray(write_recording(tmp_path / "long.mcap", synthetic_drive()).read_bytes())
    raw[len(raw) * 3 // 4: len(raw) * 3 // 4 + 64] = b"\xa5" * 64
    (tmp_path / "bad.mcap").write_bytes(bytes(raw))
    proc = run_gse("--replay", tmp_path / "bad.mcap", "--summary-json", tmp_path / "s2.json")
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "s2.json").read_text())
    assert s["damaged"] is True and s["packets"]["received_total"] > 0


def test_bad_command_lines_are_refused_by_name(tmp_path):
    proc = run_gse("--screenshot", tmp_path / "x.png")
    assert proc.returncode == 2 and "need --replay" in proc.stderr
    proc = run_gse("--replay", tmp_path / "none.mcap", "--summary-json", tmp_path / "s.json")
    assert proc.returncode == 2 and "no such file" in proc.stderr
    proc = run_gse("--replay", tmp_path / "none.mcap", "--summary-json", "s.json",
                   "--thresholds", "0.5,0.3,0.9")
    assert proc.returncode == 2 and "three increasing slip ratios in 0..1" in proc.stderr


def test_the_window_says_on_screen_that_the_recording_is_damaged(recording, tmp_path, qtbot):
    from gse.ui.replay import ReplayController
    from gse.ui.window import MainWindow
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(recording.read_bytes()[:30_000])
    window = MainWindow()
    qtbot.addWidget(window)
    window.show()
    player = Player.open(cut)
    player.set_speed(3.0)
    controller = ReplayController(window, player)
    assert window.banner.isVisible() and "RECORDING DAMAGED" in window.banner.text()
    assert controller.speed.currentText() == "3x"
    controller.speed.setCurrentText("16x")
    assert player.speed == 16.0
    qtbot.waitUntil(lambda: controller.player.finished, timeout=5000)
    controller.seek(1.0)                                          # back: rebuilt from the start
    assert window.ground.store.latest_t_s() <= 101.05
    controller.toggle()
    assert controller.player.paused
    window.close()
