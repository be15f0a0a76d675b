"""The reported slip sigma as a user meets it: `rover-bench run` on a history of their own, and the run's
``slip_sigma_coverage`` against the coverage recomputed from the arrays the run saved."""

import json
import subprocess

import numpy as np
import pytest

from tests.processes import script
from tests.scenario_files import user_scenario

PROFILE = ("[[0, 0], [6, 0], [6.05, 0.45], [11, 0.45], [11.05, 0.85], [16, 0.85], [16.05, 0.2], [22, 0.2], "
           "[30, 0.6]]")


@pytest.mark.slow
def test_the_sigma_band_of_a_users_own_history_holds_the_truth(tmp_path):
    """Steps up, up and down, then a ramp, at 2.5 cm/s on terrain seed 77 (none of it in the library): the
    2-sigma band holds the truth on at least 90 % of the judged lines, as the run's metric says."""
    path = user_scenario(tmp_path / "user_double_step.toml", "slip_steps", name='"user_double_step"',
                         seed="77", duration_s="30", speed_m_s="0.025", profile=PROFILE)
    out = tmp_path / "out"
    done = subprocess.run([script("rover-bench"), "run", str(path), "--mode", "direct", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert "user_double_step" in done.stdout, done.stderr[-2000:]
    metric = json.loads((out / "result.json").read_text())["metrics"]["slip_sigma_coverage"]
    with np.load(out / "reconstruction.npz") as saved:
        t, truth, est, sigma = (saved[k] for k in ("slip_t_s", "slip_true", "slip_filter", "slip_sigma"))
    keep = (t >= t[np.isfinite(est)][0] + 3.0) & np.isfinite(truth)
    for t_step in t[1:][np.abs(np.diff(truth)) > 0.05]:  # the judge leaves out 1.5 s after each step
        keep &= ~((t >= t_step) & (t < t_step + 1.5))
    err = np.abs(est - truth)[keep]
    mine = np.mean(np.isfinite(err) & (err <= 2 * sigma[keep]))
    assert abs(metric - mine) < 0.02, (metric, mine)
    assert metric >= 0.9, metric
