"""The onboard's results spilled to shards as it drives: read back exactly as one file per phase would be,
its memory bounded, and readable after a stop at any point (fake drivers)."""

from __future__ import annotations

import numpy as np

from estimator.onboard.app import OnboardApp
from estimator.onboard.results import (
    ResultCollector,
    load_lines,
    load_reconstruction,
    read_output,
    shard_paths,
)
from tests.estimator.onboard.test_onboard import FakeCan, FakeLrf, MotorSim, _cfg
from tests.estimator.onboard.test_results import _same_line

SHARD = 7
"""Lines per shard in these tests: several shards per phase, the last one partial."""


def _run_with_a_twin(tmp_path, steps_before_stop: int | None = None):
    """The app run with a spilling collector of SHARD lines, and an in-memory twin fed the same lines."""
    motor = MotorSim()
    app = OnboardApp(_cfg(tmp_path), FakeLrf(motor), FakeCan(motor))
    app.collector = ResultCollector(app.pipeline.config.region, shard_lines=SHARD)
    twin = ResultCollector(app.pipeline.config.region)
    keep = app.collector.add
    held = []

    def add(phase, result):
        keep(phase, result)
        twin.add(phase, result)
        held.append(max(len(rows) for rows in app.collector._rows.values()))

    app.collector.add = add
    if steps_before_stop is not None:
        for _ in range(steps_before_stop):
            app.step() if app.controller.phase != "idle" else app._send(app.controller.start())
        app.stop_event.set()
    summary = app.run()
    return app, twin, summary, held


def test_shards_read_back_as_one_file_would(tmp_path):
    _, twin, summary, held = _run_with_a_twin(tmp_path)
    out = tmp_path / "out"
    single = tmp_path / "single"
    single.mkdir()
    twin.write(single)
    (single / "summary.json").write_bytes((out / "summary.json").read_bytes())
    assert max(held) <= SHARD, "a spilling collector holds one shard's lines at most"
    for phase, rows in twin.rows.items():
        assert len(rows) > 2 * SHARD, phase
        assert len(shard_paths(out, f"lines_{phase}")) == -(-len(rows) // SHARD)
        assert not (out / f"lines_{phase}.npz").exists()
        for load in (load_lines, load_reconstruction):
            a, b = load(out, phase), load(single, phase)
            assert a.keys() == b.keys()
            for key in a:
                same = np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f")
                assert a[key].dtype == b[key].dtype and same, (phase, key)
    spilled, whole = read_output(out), read_output(single)
    assert spilled.summary["lines_processed"] == summary["lines_processed"] == twin.counts()
    for phase in whole.lines:
        assert len(spilled.lines[phase]) == len(whole.lines[phase]) == len(twin.rows[phase])
        for a, b, c in zip(spilled.lines[phase], whole.lines[phase], twin.rows[phase], strict=True):
            _same_line(a, b)
            _same_line(a, c)


def test_a_stopped_run_leaves_every_line_it_processed(tmp_path):
    _, twin, summary, _ = _run_with_a_twin(tmp_path, steps_before_stop=200)
    assert summary["stopped_by"] == "signal"
    out = read_output(tmp_path / "out")
    assert {phase: len(lines) for phase, lines in out.lines.items()} == twin.counts()
    assert [r.t_s for r in out.results] == [r.t_s for p in ("reference", "moving") for r in twin.rows[p]]


def test_the_shards_written_so_far_are_readable_before_the_end(tmp_path):
    motor = MotorSim()
    app = OnboardApp(_cfg(tmp_path), FakeLrf(motor), FakeCan(motor))
    app.collector = ResultCollector(app.pipeline.config.region, shard_lines=SHARD)
    app.collector.spill_to(tmp_path / "out")
    for _ in range(300):
        app.step() if app.controller.phase != "idle" else app._send(app.controller.start())
    spilled = load_lines(tmp_path / "out", "reference")  # as a kill would leave them: full shards only
    n = app.collector.counts()["reference"]
    assert n > SHARD and len(spilled["t_s"]) == n - n % SHARD
    assert np.all(spilled["row"] < len(spilled["t_s"])) and np.all(np.diff(spilled["row"]) >= 0)


def test_spill_to_removes_an_earlier_runs_files(tmp_path):
    (tmp_path / "lines_moving.00042.npz").write_bytes(b"old")
    (tmp_path / "lines_moving.npz").write_bytes(b"old")
    ResultCollector().spill_to(tmp_path)
    assert not list(tmp_path.iterdir())
