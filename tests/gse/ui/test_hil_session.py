"""One fault-free HIL run of slip_ramp, checked through the tool's real offscreen window:

- the rover's status packet keeps it fresh: no STALE anywhere in the run (judged on recorded time), and
  STALE within 2 s of the rover going quiet (after its last packet);
- a recording with a rover restart in the middle (the run cut 2 s before its last moving line, then the
  whole run again with onboard time going back) shows a new session, and every number in the risk box
  and the alarm table is the onboard's own log of that session (its travel_moving.npz: each moving line
  and alarm change).
"""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from estimator.protocols.recording import TELEMETRY, RecordingWriter, read_recording
from estimator.protocols.telemetry import decode_packet
from gse.link.replay import Player
from gse.ui.replay import play_headless
from tests.pace import SLIP_SPEED, pace_note
from tests.processes import script

pytestmark = [pytest.mark.slow, pytest.mark.paced]
STALE_AFTER_S = 1.5
"""rover-gse's default: the rover sends a status every second."""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("hil") / "slip_ramp"
    proc = subprocess.run([script("rover-bench"), "run", "slip_ramp", "--out", str(out), "--speed",
                           f"{SLIP_SPEED:g}"], capture_output=True, text=True, timeout=600)
    result = json.loads((out / "result.json").read_text()) if (out / "result.json").exists() else {}
    # a loaded host can hold the onboard's main loop past its CAN watch (exit 3, tests/pace.py): what it
    # sent and logged until then is judged all the same
    moving = out / "onboard" / "travel_moving.npz"
    assert proc.returncode in (0, 1, 3) and moving.exists() and len(np.load(moving)["t_s"]) > 100, (
        f"{pace_note(result.get('metrics', {}))}: {proc.stderr[-1500:]}")
    return out


def replay(open_window, path: Path, seek_s: float | None = None):
    window = open_window(size=(1400, 900), stale_after_s=STALE_AFTER_S)
    player = Player.open(path)
    play_headless(window, player, seek_s=seek_s)
    return window, player


def test_no_stale_in_a_fault_free_run_and_stale_soon_after_the_rover_goes_quiet(run_dir, open_window):
    window, player = replay(open_window, run_dir / "recording.mcap")
    rover_times = [t for t, data in zip(player.times_s, player.data, strict=True)
                   if not decode_packet(data).bench_only]
    last = rover_times[-1]                               # then the onboard ended; the bench still judged
    stale = [e.rx_s for e in window.ground.alarms.history.entries if e.event == "stale"]
    status = window.ground.counters.received.get("status", 0)
    assert all(t > last for t in stale) and status >= 20, (stale, last, status)
    gaps = np.diff(rover_times)
    worst = int(gaps.argmax())
    assert gaps.max() < STALE_AFTER_S, f"the rover was quiet {gaps.max():.2f} s at {rover_times[worst]:.2f} s"
    window.reset()                                       # the run again, up to its last rover packet
    play_headless(window, Player.open(run_dir / "recording.mcap"), seek_s=last)
    assert not window.ground.alarms.stale
    clock = {"t": last + 1.0}
    window.clock = lambda: clock["t"]
    window.redraw()
    assert not window.ground.alarms.stale
    clock["t"] = last + 1.9                              # quiet for 1.9 s: STALE
    window.redraw()
    assert window.ground.alarms.stale and "(STALE)" in window.risk.state.text()


def spliced(run_dir: Path, out: Path) -> Path:
    """The run up to its last moving line but 40 (2 s), then the whole run again (onboard time goes back)."""
    rec = read_recording(run_dir / "recording.mcap")
    log = np.load(run_dir / "onboard" / "travel_moving.npz")
    cut_t = float(log["t_s"][-40])
    msgs = sorted(rec.messages, key=lambda m: m.log_time_ns)
    cut = next(m.log_time_ns for m in msgs
               if m.topic == TELEMETRY and decode_packet(m.data).name == "estimator_state"
               and decode_packet(m.data).t_s >= cut_t)
    first = [m for m in msgs if m.log_time_ns < cut]
    shift = cut + 1_000_000_000 - msgs[0].log_time_ns
    writer = RecordingWriter(out)
    for m in first:
        writer.add(m.topic, m.data, log_time_ns=m.log_time_ns)
    for m in msgs:
        writer.add(m.topic, m.data, log_time_ns=m.log_time_ns + shift)
    writer.close()
    return out


def test_a_restart_in_the_middle_shows_the_new_session_as_the_onboard_logged_it(run_dir, open_window,
                                                                                   tmp_path):
    window, _ = replay(open_window, spliced(run_dir, tmp_path / "restart.mcap"))
    log = np.load(run_dir / "onboard" / "travel_moving.npz")
    names = {1: "CAUTION", 2: "WARNING", 3: "STUCK"}
    assert window.ground.session == 2 and window.risk.session.text().startswith("SESSION 2 from")
    t, slip, sigma = log["t_s"], log["slip"], log["slip_sigma"]
    last = int(np.flatnonzero(np.isfinite(slip))[-1])
    # the alarm table: one row per level the onboard raised and holds at the end, its own numbers
    levels = [int(v) for v in log["alarm_level"]]
    held = {lvl: i for i, lvl in enumerate(levels) if lvl > 0 and all(v >= lvl for v in levels[i:])}
    table = window.alarms.table
    rows = {table.item(r, 0).text(): [table.item(r, c).text() for c in range(table.columnCount())]
            for r in range(table.rowCount())}
    assert set(rows) == {names[lvl] for lvl in held}
    for lvl, i in held.items():
        row = rows[names[lvl]]
        expected = [f"{log['alarm_value'][i]:.3f}", f"{log['alarm_threshold'][i]:.3f}",
                    f"{log['alarm_sigma'][i]:.3f}", f"{log['alarm_t_s'][i]:.2f}",
                    f"{t[-1] - log['alarm_t_s'][i]:.1f}", "1"]
        assert row[2:8] == expected, (names[lvl], row)
    # the risk box: the level, since when and how long (the table's own), the latest measured slip
    top = max(held) if held else 0
    box = window.risk
    assert box.state.text().removesuffix("  (STALE)") == (names[top] if top else "NONE")   # quiet at its end
    if top:
        since = log["alarm_t_s"][held[top]]
        assert box.since.text() == (f"{names[top].lower()} for {t[-1] - since:.1f} s "
                                    f"(since onboard t={since:.2f} s)")
    assert box.measured.text().startswith(f"measured slip {slip[last]:.3f} +- {sigma[last]:.3f} "
                                          f"(onboard, t={t[last]:.2f} s)")
    xs = window.plots.slip.getData()[0]
    assert xs.min() >= t[0] - 1.0                         # no point of the first session on the plot
