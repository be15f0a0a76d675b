"""Large .npz files written and read a block of rows at a time (scenarios.judging.npz_stream)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from bench.truth import TruthLog
from scenarios.judging.npz_stream import Rows, iter_rows, npy_head, write_npz
from scenarios.runners.direct import truth_rows


def _blocks(rng: np.random.Generator) -> list[np.ndarray]:
    return [rng.normal(size=(n, 3)) for n in (5, 0, 17, 1)]


@pytest.mark.parametrize("compress", [False, True])
def test_rows_are_written_as_the_joined_array(tmp_path, compress):
    rng = np.random.default_rng(1)
    blocks = _blocks(rng)
    whole = {"a": np.arange(4), "b/c": np.ones((2, 2), bool)}
    path = write_npz(tmp_path / "x.npz", {**whole, "rows": Rows(lambda: iter(blocks))}, compress)
    with np.load(path) as data:
        assert sorted(data.files) == ["a", "b/c", "rows"]
        np.testing.assert_array_equal(data["rows"], np.concatenate(blocks))
        np.testing.assert_array_equal(data["b/c"], whole["b/c"])
    assert npy_head(path, "rows") == ((23, 3), np.dtype(float))
    got = list(iter_rows(path, "rows", block_bytes=7 * 24))
    assert [len(b) for b in got] == [7, 7, 7, 2]
    np.testing.assert_array_equal(np.concatenate(got), np.concatenate(blocks))


def test_rows_of_mixed_dtypes_take_the_joined_dtype_and_none_the_empty(tmp_path):
    path = write_npz(tmp_path / "y.npz", {"mixed": Rows(lambda: iter([np.array([1, 2]), np.array([0.5])])),
                                          "none": Rows(lambda: iter(()), empty=np.empty((0, 3)))})
    with np.load(path) as data:
        np.testing.assert_array_equal(data["mixed"], np.concatenate([np.array([1, 2]), np.array([0.5])]))
        assert data["mixed"].dtype == np.float64
        assert data["none"].shape == (0, 3)
    with pytest.raises(ValueError, match="do not join"):
        write_npz(tmp_path / "z.npz", {"bad": Rows(lambda: iter([np.ones((2, 3)), np.ones((2, 4))]))})


def test_the_truth_written_a_chunk_at_a_time_is_save_npz_s(tmp_path):
    truth = TruthLog()
    truth.spill_to(tmp_path / "chunks", chunk_records=4)
    for i in range(11):
        truth.record("lrf", i * 0.025, hit=np.full((6, 3), float(i)), ids=np.arange(6) + i)
        truth.record("rover", i * 0.02, x=float(i), held=bool(i % 2))
    streamed = write_npz(tmp_path / "streamed.npz", truth_rows(truth))
    whole = truth.save_npz(tmp_path / "whole.npz")
    with np.load(streamed) as a, np.load(whole) as b:
        assert a.files == b.files
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key])
            assert a[key].dtype == b[key].dtype
    assert truth.chunk_count("lrf") == 3  # two chunks spilled, three records in memory
    np.testing.assert_array_equal(truth.channel("lrf", keys=["t"])["t"], np.arange(11) * 0.025)
    assert list(truth.channel("lrf", since_s=0.2, keys=["ids"])) == ["ids"]


def test_a_long_truth_is_written_and_read_back_in_bounded_memory(tmp_path):
    """40 MB of line truth (2,000 lines of 800 rays) written and read back with well under its size
    allocated at once: the end of a long run never holds a whole array."""
    rng = np.random.default_rng(2)
    truth = TruthLog()
    truth.spill_to(tmp_path / "chunks", chunk_records=100)
    line = rng.normal(size=(800, 3))
    for i in range(2000):
        truth.record("lrf", i * 0.025, hit_points_world=line + i, tilt_deg=np.full(800, 0.01 * i))
    total = 2000 * 800 * 4 * 8
    tracemalloc.start()
    try:
        path = write_npz(tmp_path / "truth.npz", truth_rows(truth))
        _, write_peak = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        rows = 0
        for block in iter_rows(path, "lrf/hit_points_world", block_bytes=1 << 20):
            rows += len(block)
        _, read_peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert rows == 2000
    assert write_peak < total / 8, f"writing took {write_peak / 1e6:.1f} MB at once of {total / 1e6:.0f} MB"
    assert read_peak < total / 8, f"reading took {read_peak / 1e6:.1f} MB at once of {total / 1e6:.0f} MB"


def test_the_report_s_arrays_are_asked_for_without_being_read(tmp_path):
    from scenarios.report.data import LazyNpz

    arrays = {"lrf/hit_points_world": np.ones((50, 4, 3)), "lrf/t": np.arange(50.0)}
    path = write_npz(tmp_path / "r.npz", arrays)
    lrf = LazyNpz(path).prefixed("lrf/")
    assert "hit_points_world" in lrf and "missing" not in lrf
    assert lrf.head("hit_points_world") == ((50, 4, 3), np.dtype(float))
    assert sum(len(b) for b in lrf.rows("hit_points_world")) == 50
    assert lrf._cache == {}, "asking for an array, its shape or its rows reads none of it whole"
