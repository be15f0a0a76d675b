"""The onboard's output folder read back: every field of every line as the app held it (fake drivers)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from estimator.onboard.app import OnboardApp
from estimator.onboard.results import read_output
from tests.estimator.onboard.test_onboard import FakeCan, FakeLrf, MotorSim, _cfg


def _same_line(a, b) -> None:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.shape == y.shape and np.array_equal(x, y), f.name
        elif isinstance(x, float) and math.isnan(x):
            assert math.isnan(y), f.name
        else:
            assert x == y, f.name


def test_read_output_gives_back_the_lines_the_app_wrote(tmp_path):
    motor = MotorSim()
    app = OnboardApp(_cfg(tmp_path), FakeLrf(motor), FakeCan(motor))
    summary = app.run()
    output = read_output(tmp_path / "out")
    assert output.records is None  # no slip stage in this config
    assert output.summary["lines_processed"] == summary["lines_processed"]
    for phase, rows in app.collector.rows.items():
        back = output.lines[phase]
        assert len(back) == len(rows) > 0
        for a, b in zip(rows, back, strict=True):
            _same_line(a, b)
            assert b.valid.sum() == len(b.steps)  # the mask over every range, not ones
        assert any(len(b.steps) for b in back)
    held = [r.t_s for p in ("reference", "moving") for r in app.collector.rows[p]]
    assert [r.t_s for r in output.results] == held
    later = read_output(tmp_path / "out", lambda t: t + 100.0)  # re-stamped: the pose moves with its line
    first, kept = later.lines["moving"][0], app.collector.rows["moving"][0]
    assert first.t_s == kept.t_s + 100.0 and first.pose.t_s == kept.pose.t_s + 100.0
