"""Judging a long run's lines read back a shard at a time: the metrics of the lines held in a list, in
memory that does not grow with the run (scenarios.judging.judge, scenarios.judging.onboard_lines)."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from bench.truth import TruthLog
from estimator.geometry.pairing import Attitude
from estimator.mapping.odometry import Pose
from estimator.mapping.pipeline import LineResult
from estimator.onboard.results import line_arrays, shard_file, write_summary
from scenarios.format.onboard import timeline_of_phases
from scenarios.judging import judge as judge_module
from scenarios.judging.judge import Moments, judge
from scenarios.judging.npz_stream import write_npz
from scenarios.judging.onboard_lines import AllLines, ShardedLines, read_failed, read_output_sharded
from scenarios.runners.hil import truth_stamp, truth_stamper

RAYS = 300
PHASES = {"reference": [0.0, 2.0], "return": [2.0, 4.0], "moving": [4.0, 45.0]}
"""50 standing lines, then 1,600 moving lines (25 ms apart)."""
MOVING = 1600


def _line(i: int, t_s: float, rng: np.random.Generator) -> tuple[LineResult, np.ndarray]:
    """A line of points on the paper's region (near z = 0) and its true hit points."""
    xy = np.column_stack([rng.uniform(-1.2, 0.7, RAYS), rng.uniform(1.1, 2.9, RAYS)])
    true = np.column_stack([xy, 0.01 * np.sin(xy[:, 0] * 3)])
    comp = true + rng.normal(scale=0.003, size=true.shape)
    unc = comp + np.array([0.0, 0.0, 0.02 * math.sin(t_s)])
    line = LineResult(i, t_s, 0.1, Attitude(0.001, 0.002, 0.0), Pose(t_s), comp, unc, np.arange(RAYS),
                      np.ones(RAYS, bool), False)
    return line, true


@pytest.fixture(scope="module")
def long_run(tmp_path_factory):
    """An onboard folder of 1,650 lines in shards of 200, one of its first 800 moving lines (the same shards
    linked), and the truth spilled in chunks of 100."""
    rng = np.random.default_rng(3)
    folder = tmp_path_factory.mktemp("long_run")
    onboard = folder / "onboard"
    onboard.mkdir()
    truth = TruthLog()
    truth.spill_to(folder / "truth_chunks", chunk_records=100)
    lines = {"reference": [], "moving": []}
    times = {"reference": np.arange(50) * 0.04 + 0.01, "moving": np.arange(MOVING) * 0.025 + 4.01}
    for phase, ts in times.items():
        for t in ts:
            line, true = _line(len(lines[phase]), float(t), rng)
            lines[phase].append(line)
            truth.record("lrf", float(t), hit_points_world=true)
    for k in range(int(46 / 0.02)):
        truth.record("rover", k * 0.02, x=0.0, y=0.0, z=0.0, roll=0.001, pitch=0.002, yaw=0.0)
    for phase, rows in lines.items():
        for k in range(0, len(rows), 200):
            np.savez(onboard / shard_file(f"lines_{phase}", k // 200), **line_arrays(rows[k:k + 200]))
    write_summary(onboard, {"phases": PHASES, "lines_lost": 0})
    half = folder / "half"
    half.mkdir()
    for path in onboard.iterdir():
        if not path.name.startswith("lines_moving.") or int(path.name.split(".")[1]) < 4:
            (half / path.name).symlink_to(path)
    return onboard, truth, lines, half


def _judged(results, truth):
    tl = timeline_of_phases(PHASES)
    return judge(results, truth, tl, lines_emitted_moving=MOVING)


def test_the_lines_read_back_a_shard_at_a_time_are_judged_as_those_in_a_list(long_run):
    onboard, truth, lines, _ = long_run
    in_list = _judged(lines["reference"] + lines["moving"], truth).metrics
    output = read_output_sharded(onboard)
    assert [len(output.lines[p]) for p in ("reference", "moving")] == [50, MOVING]
    sharded = _judged(AllLines(output), truth).metrics
    assert sharded == in_list  # one block: the same arrays judged, the same numbers
    assert in_list["moving_lines"] == MOVING and in_list["compensated_mesh_points"] > 0
    assert read_failed(output) is None


def test_a_run_judged_in_many_blocks_has_the_metrics_of_one(long_run, monkeypatch):
    onboard, truth, lines, _ = long_run
    one = _judged(lines["reference"] + lines["moving"], truth).metrics
    monkeypatch.setattr(judge_module, "BLOCK_POINTS", 100 * RAYS)
    many = _judged(AllLines(read_output_sharded(onboard)), truth).metrics
    assert one.keys() == many.keys()
    for key, value in one.items():
        assert many[key] == pytest.approx(value, rel=1e-9, nan_ok=True), key


def _judging_peak(onboard, truth, folder) -> tuple[int, dict]:
    """The most memory allocated at once judging a folder's lines and writing the judged arrays."""
    output = read_output_sharded(onboard)
    tracemalloc.start()
    try:
        judged = _judged(AllLines(output), truth)
        write_npz(folder / "reconstruction.npz", judged.arrays, compress=True)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak, judged.metrics


def test_judging_a_long_run_holds_a_block_not_the_run(long_run, monkeypatch, tmp_path):
    """Judging 1,600 moving lines takes no more memory at once than judging 800 (the other 800 are 8.6 MB
    of points and true hits): a block of lines is held, never the run."""
    onboard, truth, _, half = long_run
    monkeypatch.setattr(judge_module, "BLOCK_POINTS", 100 * RAYS)
    (tmp_path / "half").mkdir()
    peak_half, metrics_half = _judging_peak(half, truth, tmp_path / "half")
    peak_full, metrics_full = _judging_peak(onboard, truth, tmp_path)
    assert (metrics_half["moving_lines"], metrics_full["moving_lines"]) == (800, MOVING)
    more = 800 * RAYS * 3 * 8 * 3
    grown = peak_full - peak_half
    assert grown < more / 4, (f"judging twice the lines took {grown / 1e6:.1f} MB more at once "
                              f"({peak_half / 1e6:.1f} -> {peak_full / 1e6:.1f})")
    with np.load(tmp_path / "reconstruction.npz") as data:
        assert data["moving_points_compensated"].shape == (MOVING * RAYS, 3)


def test_a_damaged_shard_is_a_read_failure(long_run, tmp_path):
    onboard, _, _, _ = long_run
    copy = tmp_path / "onboard"
    copy.mkdir()
    for path in onboard.iterdir():
        copy.joinpath(path.name).write_bytes(path.read_bytes())
    shard = copy / shard_file("lines_moving", 3)
    data = dict(np.load(shard))
    del data["local_compensated"]
    np.savez(shard, **data)
    lines = ShardedLines(copy, "moving")
    assert len(lines) == MOVING
    with pytest.raises(KeyError):
        list(lines)
    assert lines.error is not None
    assert lines[5].index == 5


def test_moments_of_blocks_are_those_of_the_whole():
    rng = np.random.default_rng(4)
    e = rng.normal(0.3, 2.0, 10_001)
    one, many = Moments(), Moments()
    one.add(e)
    for part in np.array_split(e, 7):
        many.add(part)
    many.add(np.empty(0))
    assert one.mean_abs() == float(np.mean(np.abs(e))) and one.std() == float(np.std(e))
    assert many.n == len(e)
    assert many.mean_abs() == pytest.approx(np.mean(np.abs(e)), rel=1e-12)
    assert many.std() == pytest.approx(np.std(e), rel=1e-12)
    assert math.isnan(Moments().mean_abs()) and math.isnan(Moments().std())


def test_the_stamper_finds_the_times_truth_stamp_finds():
    rng = np.random.default_rng(5)
    times = np.cumsum(rng.uniform(0.001, 0.03, 500))
    stamp = truth_stamper(times)
    probes = [*rng.uniform(-1, times[-1] + 1, 2000), *times[:50], *(times[:50] + 0.0005),
              *((times[:-1] + times[1:]) / 2)[:50], float("nan")]
    for t in probes:
        a, b = stamp(t), truth_stamp(times, t)
        assert a == b or (math.isnan(a) and math.isnan(b)), t
    shuffled = rng.permutation(times)
    assert truth_stamper(shuffled)(float(times[7])) == truth_stamp(shuffled, float(times[7]))
    assert truth_stamper(np.empty(0))(1.5) == 1.5


def test_the_mesh_is_asked_a_few_points_at_a_time_with_the_same_errors(long_run, monkeypatch):
    from estimator.geometry.region import PAPER_REGION
    from scenarios.judging.accuracy import MeshReference

    _, _, lines, _ = long_run
    mesh = MeshReference.from_points(judge_module.standing_points(lines["reference"]), PAPER_REGION)
    points = np.concatenate([r.points_uncompensated for r in lines["moving"][:40]])
    monkeypatch.setattr(judge_module, "QUERY_POINTS", 999)
    chunked = judge_module._mesh_errors(mesh, points, PAPER_REGION)
    np.testing.assert_array_equal(chunked, mesh.mesh_errors(points, PAPER_REGION).errors)
    assert len(judge_module._mesh_errors(mesh, points[:0], PAPER_REGION)) == 0
