"""Alarm delays count from when the slip is defined: `rover-bench run` on a file of its own whose slip is
high from the start and steps up during a stand (no slip is defined while the wheels stand)."""

import json
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.processes import script
from tests.scenario_files import user_scenario

LEVELS = {"none": 0, "caution": 1, "warning": 2, "stuck": 3}
THRESHOLDS = {"warning": 0.5, "stuck": 0.9}  # the onboard's defaults (estimator.slip.alarms.AlarmConfig)


def scenario(tmp_path: Path, seed: int = 21, duration_s: float = 20, stops: str = "[[6, 8]]",
             profile: str = "[[0, 0.6], [7, 0.6], [7.05, 0.95], [20, 0.95]]") -> Path:
    """slip_stop_go's world, by default 0.6 from the start, a stand at 6-8 s with a step to 0.95 inside it
    (20 s: at the datasheet sensor the stuck alarm rises some 13 s after the stand, past a 14 s drive)."""
    return user_scenario(tmp_path / "slip_while_standing.toml", "slip_stop_go", name='"slip_while_standing"',
                         seed=str(seed), duration_s=str(duration_s), stops=stops, profile=profile)


def run(tmp_path: Path, path: Path) -> tuple[subprocess.CompletedProcess, Path]:
    out = tmp_path / "out"
    done = subprocess.run([script("rover-bench"), "run", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert "slip_while_standing" in done.stdout, done.stderr[-2000:]
    return done, out


def expected_delay(truth: dict, alarms: list[tuple[float, int]], level: str) -> float:
    """The delay as docs/scenarios.md defines it, the truth taken only where the wheels turn: from the
    first turning moment with the truth at the threshold to the alarm reaching the level."""
    t, cmd = truth["rover/t"], truth["rover/commanded_m"]
    turning = np.gradient(cmd, t) >= 1e-3
    above = turning & (truth["rover/slip_profile"] >= THRESHOLDS[level])
    rise = float(t[np.argmax(above)])
    later = [ta for ta, lv in alarms if lv >= LEVELS[level] and ta > rise - 0.5]
    return later[0] - rise if later else math.inf


@pytest.mark.slow
def test_a_rise_while_standing_is_timed_from_when_the_wheels_turn(tmp_path):
    done, out = run(tmp_path, scenario(tmp_path))
    found = re.findall(r"stuck-risk (\w+) at t=([\d.]+) s", done.stderr)
    alarms = [(float(t), LEVELS[lv]) for lv, t in found]
    metrics = json.loads((out / "result.json").read_text())["metrics"]
    truth = dict(np.load(out / "truth.npz"))
    assert metrics["truth_blocked_s"] == 0.0
    for level in THRESHOLDS:
        want = expected_delay(truth, alarms, level)
        assert metrics[f"{level}_rises"] == 1, metrics
        got = metrics[f"{level}_delay_s"]
        assert math.isfinite(want), (level, alarms)          # the level rose: there is a delay to time
        assert abs(got - want) <= 0.021, (level, got, want, alarms)
    # the drive starts after the standing sweep (about 12.5 s of bench time): a delay timed from t = 0
    warned = next(t for t, lv in alarms if lv >= LEVELS["warning"])
    assert metrics["warning_delay_s"] < warned - 12.0, (metrics["warning_delay_s"], warned)


@pytest.mark.slow
def test_a_stand_at_the_start_delays_the_settling_time(tmp_path):
    """A stand at 0-3 s: the slip filter first sees the rover move at 3 s, so the slip RMSE settles for
    3 s from there, as it does from the start of every other drive (it counted from the drive's start,
    so the filter's whole cold start was judged)."""
    path = scenario(tmp_path, seed=33, duration_s=9, stops="[[0, 3]]", profile="[[0, 0.4], [9, 0.4]]")
    _, out = run(tmp_path, path)
    metrics = json.loads((out / "result.json").read_text())["metrics"]
    truth, lines = np.load(out / "truth.npz"), np.load(out / "reconstruction.npz")
    t = truth["rover/t"]
    turning = np.gradient(truth["rover/commanded_m"], t) >= 1e-3
    first_turn = float(t[np.argmax(turning)])
    starts = np.flatnonzero(turning[1:] & ~turning[:-1])
    assert len(starts) == 1, t[starts + 1]  # once, at the stand's end (not for a tick before it)
    keep = lines["slip_t_s"] >= first_turn + 3.0
    err = np.nan_to_num(lines["slip_filter"] - np.interp(lines["slip_t_s"], t, truth["rover/slip_profile"]),
                        nan=1.0)[keep]
    assert keep.sum() > 30
    assert metrics["slip_rmse"] == pytest.approx(float(np.sqrt(np.mean(err**2))), abs=1e-9)


def test_a_slip_rmse_with_no_line_to_judge_says_why(tmp_path):
    """A drive of 2 s ends before the 3 s of settling: the criterion fails, naming what the metric needs."""
    done, _ = run(tmp_path, scenario(tmp_path, duration_s=2, stops="[]", profile="[[0, 0.2]]"))
    assert done.returncode == 1
    line = next(ln for ln in done.stdout.splitlines() if "slip_rmse" in ln and "FAIL" in ln)
    assert "is NaN" in line and "3 s after the wheels first turn" in line, line
