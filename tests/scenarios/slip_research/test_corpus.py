"""The recorded-drive corpus: save/load round trip and the filter replayed against the truth (no sim)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.slip.filter import SlipFilterConfig
from estimator.slip.travel import TravelConfig
from scenarios.slip_research.corpus import LINE_FIELDS, TRUTH_FIELDS, load, replay, save, settled_max


def drive(seed: int, slip_after_s: float | None = None, sigma_m: float = 0.002) -> dict:
    """A 30 s drive at 2 cm/s with white per-line errors; slip 0.8 from slip_after_s (None: no slip)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 30.0, 0.05)
    s = np.zeros_like(t) if slip_after_s is None else np.where(t >= slip_after_s, 0.8, 0.0)
    d_cmd = np.full(t.size, 0.02 * 0.05)
    true_y = np.cumsum((1 - s) * d_cmd)
    y = true_y + rng.normal(0.0, sigma_m, t.size)
    return {"t_s": t, "y_m": y, "d_m": np.r_[y[0], np.diff(y)], "sigma_m": np.full(t.size, sigma_m),
            "valid": np.ones(t.size, bool), "d_cmd_m": d_cmd, "v_cmd_mps": np.full(t.size, 0.02),
            "true_y_m": true_y, "true_slip": s, "truth_t_s": t, "truth_slip": s,
            "truth_driving": np.ones(t.size, bool), "move_start_s": np.float64(0.0)}


def test_save_and_load_keep_every_column_and_the_metadata(tmp_path):
    d = drive(0)
    back = load(save(tmp_path / "d.npz", d, name="noslip", seed=7, speed_cm_s=2.0))
    assert back["meta"] == {"name": "noslip", "seed": 7, "speed_cm_s": 2.0}
    for k in (*LINE_FIELDS, *TRUTH_FIELDS):
        np.testing.assert_array_equal(back[k], d[k])


def test_replay_judges_the_filter_on_the_truth():
    quiet = replay(drive(1))
    assert quiet["metrics"]["false_alarms"] == 0 and settled_max(drive(1), quiet) < 0.3
    step = replay(drive(2, slip_after_s=15.0))
    assert step["metrics"]["warning_rises"] == 1 and step["metrics"]["warning_delay_s"] < 2.0
    assert abs(step["slip"][-1] - 0.8) < 0.1


def test_replay_uses_the_given_config():
    """A jump test that never fires follows the same step more slowly (the replay takes the config)."""
    slow = TravelConfig(slip_filter=dataclasses.replace(SlipFilterConfig(), glr_threshold=1e12))
    d = drive(3, slip_after_s=15.0)
    assert replay(d, slow)["metrics"]["warning_delay_s"] > replay(d)["metrics"]["warning_delay_s"]


def test_a_file_that_is_not_a_whole_drive_is_refused_with_what_is_missing(tmp_path):
    d = drive(4)
    del d["sigma_m"]
    with pytest.raises(ConfigError, match="sigma_m"):
        load(save(tmp_path / "part.npz", d))
    short = drive(4)
    short["y_m"] = short["y_m"][:-1]
    with pytest.raises(ConfigError, match="differ in length"):
        load(save(tmp_path / "short.npz", short))
    (tmp_path / "junk.npz").write_text("not a drive")
    with pytest.raises(ConfigError, match="not a recorded drive"):
        load(tmp_path / "junk.npz")
