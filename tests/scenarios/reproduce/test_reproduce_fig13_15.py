"""Reproductions fig13 and fig15 in tiny versions: JSON shape and the measured character."""

import argparse
import json

import numpy as np
import pytest

from estimator.errors import ConfigError
from scenarios.registry import get_reproduction
from scenarios.reproduce import fig13, fig15, slip_common


@pytest.fixture(scope="module")
def fig15_tiny():
    return fig15.compute(n_terrains=1, n_lines=6, source="synthetic")


def test_fig15_json_shape(fig15_tiny):
    r = fig15_tiny
    json.dumps(r, allow_nan=False)
    assert r["source"] == "synthetic"
    assert set(r["fig15"]) == {*fig15.COMBOS, "dense"}
    for per_n in r["fig15"].values():
        assert set(per_n) == {"2", "4", "10", "20"}
        assert all(len(v) == 2 and (v == [None, None] or np.isfinite(v).all()) for v in per_n.values())
    assert np.isfinite(r["fig15"]["dense"]["10"]).all()
    assert set(r["invalid_lines"]) == set(fig15.COMBOS)
    assert all(isinstance(v, bool) for v in r["checks"].values())


def test_fig15_common_lines_are_valid_for_every_method(fig15_tiny):
    r = fig15_tiny
    assert 0 < r["common_lines"] <= r["lines"]
    assert set(r["common_10_features"]) == {*fig15.COMBOS, "dense"}
    assert all(v[0] is not None for v in r["common_10_features"].values())


def test_unknown_source_is_named():
    with pytest.raises(ConfigError, match="synthetic"):
        fig15.compute(n_terrains=1, source="moon")
    with pytest.raises(ConfigError, match="bench"):
        fig13.compute(n_terrains=1, source="moon")


def test_fig15_dense_beats_the_feature_matchers(fig15_tiny):
    dense = fig15_tiny["fig15"]["dense"]["10"][0]
    assert all(dense < fig15_tiny["fig15"][k]["10"][0] for k in fig15.COMBOS)
    assert fig15_tiny["dense_summary"]["rmse_mm"] < 5.0


def test_fig13_synthetic_json_shape_and_m2_grows_with_tilt():
    r = fig13.compute(n_terrains=1, n_lines=3, source="synthetic")
    json.dumps(r)
    assert r["source"] == "synthetic"
    assert set(r["fig13"]) == {"F1M2", "F1M2z", "dense"}
    assert set(r["fig13"]["dense"]) == {str(t) for t in fig13.TILTS_DEG}
    assert r["checks"]["F1M2 error grows with the tilt (mean of the 3 farthest > 3 nearest)"]


@pytest.mark.slow
def test_fig13_on_the_bench_two_tilts():
    r = fig13.compute(n_terrains=1, source="bench", tilts_deg=(40, 70))
    json.dumps(r, allow_nan=False)
    assert r["source"] == "bench" and r["tilts_deg"] == [40, 70]
    assert r["lines_per_tilt"] >= 30  # 2 s of driving, one line per 50 ms, less the first
    for k in ("F1M2", "dense"):
        assert all(r["invalid_lines"][k][t] < r["lines_per_tilt"] for t in ("40", "70"))
    assert r["fig13"]["dense"]["40"][0] < 20.0


def test_registered():
    assert get_reproduction("fig13") is fig13.main
    assert get_reproduction("fig15") is fig15.main


def test_fig15_main_writes_the_plot(tmp_path, monkeypatch):
    asked = []
    monkeypatch.setattr(fig15, "compute",
                        lambda n_terrains, source: asked.append(source) or _fake_fig15())
    r = fig15.main(argparse.Namespace(json=None, out=str(tmp_path), seeds=1))
    assert r["passed"] is False and (tmp_path / "fig15.png").stat().st_size > 1000
    fig15.main(argparse.Namespace(json=None, out=None, seeds=1, source="synthetic"))
    assert asked == ["bench", "synthetic"]  # the bench unless args.source says otherwise


def _fake_fig15():
    per_n = {str(n): [1.0 + n, 0.5] for n in fig15.FEATURE_COUNTS}
    fig = {k: dict(per_n) for k in (*fig15.COMBOS, "dense")}
    common = {k: [1.0, 0.5] for k in fig}
    return {"fig15": fig, "common_10_features": common, "checks": {"x": False}, "source": "synthetic"}


@pytest.mark.slow
def test_terrain_map_is_the_bench_terrain_in_the_standing_frame():
    run = fig15.fixed_tilt_run(50.0, 0.3, 3, 1.0)
    rm = fig15.terrain_map(run)
    base = slip_common.standing_base(run.ref, run.rover)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-2.0, 2.0, 300), rng.uniform(0.5, 4.0, 300)
    want = run.terrain.height_at(x + base["x"], y + base["y"]) - base["z"]
    diff = np.abs(rm.height(x, y) - want)  # the grid re-gridded at 1 cm: exact but on rock flanks
    assert np.median(diff) < 2e-4 and diff.max() < 0.01
    errs = slip_common.bench_travel_errors_mm({"dense": fig15.get_matcher("dense")}, run, refmap=rm)["dense"]
    assert errs.size == len(run.moving) - 1 and np.isfinite(errs).any()


def test_fixed_tilt_run_refuses_an_unknown_lrf_preset_naming_the_known():
    with pytest.raises(ConfigError, match=r"ideal.*datasheet"):
        slip_common.fixed_tilt_run(50.0, 0.3, 3, 1.0, "bogus")
