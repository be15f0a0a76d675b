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

LIBRARY = Path(__file__).resolve().parents[3] / "scenarios" / "library"
LEVELS = {"none": 0, "caution": 1, "warning": 2, "stuck": 3}
THRESHOLDS = {"warning": 0.5, "stuck": 0.9}  # the onboard's defaults (estimator.slip.alarms.AlarmConfig)


def scenario(tmp_path: Path) -> Path:
    """slip_stop_go's world, 0.6 from the start, a stand at 6-8 s with a step to 0.95 inside it."""
    text = (LIBRARY / "slip_stop_go.toml").read_text(encoding="utf-8")
    for key, value in (("name", '"slip_while_standing"'), ("seed", "21"), ("duration_s", "14"),
                       ("stops", "[[6, 8]]"), ("profile", "[[0, 0.6], [7, 0.6], [7.05, 0.95], [14, 0.95]]")):
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text, count=1)
        assert n == 1, key
    path = tmp_path / "slip_while_standing.toml"
    path.write_text(text, encoding="utf-8")
    return path


def expected_delay(truth: dict, alarms: list[tuple[float, int]], level: str) -> float:
    """The delay by the README's definition, the truth taken only where the wheels turn: from the first
    turning moment with the truth at the threshold to the alarm reaching the level."""
    t, cmd = truth["rover/t"], truth["rover/commanded_m"]
    turning = np.gradient(cmd, t) >= 1e-3
    above = turning & (truth["rover/slip_profile"] >= THRESHOLDS[level])
    rise = float(t[np.argmax(above)])
    later = [ta for ta, lv in alarms if lv >= LEVELS[level] and ta > rise - 0.5]
    return later[0] - rise if later else math.inf


@pytest.mark.slow
def test_a_rise_while_standing_is_timed_from_when_the_wheels_turn(tmp_path):
    out = tmp_path / "out"
    done = subprocess.run([script("rover-bench"), "run", str(scenario(tmp_path)), "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert "slip_while_standing" in done.stdout, done.stderr[-2000:]
    found = re.findall(r"stuck-risk (\w+) at t=([\d.]+) s", done.stderr)
    alarms = [(float(t), LEVELS[lv]) for lv, t in found]
    metrics = json.loads((out / "result.json").read_text())["metrics"]
    truth = dict(np.load(out / "truth.npz"))
    assert metrics["truth_blocked_s"] == 0.0
    for level in THRESHOLDS:
        want = expected_delay(truth, alarms, level)
        assert metrics[f"{level}_rises"] == 1, metrics
        got = metrics[f"{level}_delay_s"]
        assert got == want if math.isinf(want) else abs(got - want) <= 0.021, (level, got, want, alarms)
    # the drive starts after the standing sweep (about 12.5 s of bench time): a delay timed from t = 0
    assert metrics["warning_delay_s"] < 10.0, metrics["warning_delay_s"]
