"""rover-gse headless control: --seek shows that moment, --tab the tab asked for, --speed paces the play."""

import json
import time

import pytest

from tests.gse.link.test_replay import run_gse
from tests.gse.recordings import synthetic_drive, write_recording

ALARM_APID = b"\x09\x02"


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return write_recording(tmp_path_factory.mktemp("rec") / "recording.mcap", synthetic_drive())


def alarm_play_times():
    items = synthetic_drive()
    return [t - items[0][0] for t, _, data in items if data[:2] == ALARM_APID]


def test_seek_and_tab_show_that_moment_in_that_tab(recording, tmp_path):
    caution, warning, _ = alarm_play_times()
    seek = round(caution + 0.5 * (warning - caution), 2)
    png, summary = tmp_path / "shot.png", tmp_path / "s.json"
    proc = run_gse("--replay", recording, "--seek", seek, "--tab", "alarm", "--screenshot", png,
                   "--summary-json", summary)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(summary.read_text())
    assert s["recording"]["tab"] == "Alarm history" and s["recording"]["play_time_s"] == pytest.approx(seek)
    assert s["stuck_risk"]["name"] == "caution" and [a["name"] for a in s["alarms"]] == ["caution"]
    assert 0 < s["recording"]["packets_played"] < s["recording"]["messages"]
    assert s["onboard_time_s"][1] <= 100.0 + seek + 1e-6 and s["last_verdict"] is None
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_speed_paces_a_headless_play(recording, tmp_path):
    start = time.monotonic()
    proc = run_gse("--replay", recording, "--speed", 4, "--summary-json", tmp_path / "s.json")
    took = time.monotonic() - start
    assert proc.returncode == 0, proc.stderr
    assert took >= 12.0 / 4                                # the 12 s recording at 4x: 3 s at least
    s = json.loads((tmp_path / "s.json").read_text())
    assert [a["name"] for a in s["alarms"]] == ["caution", "warning", "stuck"]
    assert s["recording"]["play_time_s"] == pytest.approx(12.0)


@pytest.mark.parametrize(("args", "message"), [
    (("--tab", "nonsense"), "--tab 'nonsense': allowed 'Live', 'Scenarios', 'Alarm history'"),
    (("--seek", "-1"), "--seek -1.0: allowed a play time in seconds >= 0"),
])
def test_bad_headless_control_is_refused_by_name(recording, tmp_path, args, message):
    proc = run_gse("--replay", recording, *args, "--summary-json", tmp_path / "s.json")
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr


def test_a_part_of_the_window_is_shot_alone(recording, tmp_path):
    whole, risk = tmp_path / "whole.png", tmp_path / "risk.png"
    for png, part in ((whole, "window"), (risk, "risk")):
        proc = run_gse("--replay", recording, "--seek", 9, "--screenshot", png, "--screenshot-part", part)
        assert proc.returncode == 0, proc.stderr
    width = lambda png: int.from_bytes(png.read_bytes()[16:20], "big")   # noqa: E731 (the PNG's IHDR)
    assert width(whole) == 1400 and 200 < width(risk) < 1400
