"""The paper's reproductions of sections 3-4 (table3, fig9, fig5) in small, fast versions."""

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from scenarios.reproduce.common import within_10mm
from scenarios.reproduce.compensation import fig5, fig9, table3
from scenarios.reproduce.compensation.table3 import CASES, Table3Config


def _args(**kw):
    return argparse.Namespace(**{"json": None, "out": None, "seeds": None, **kw})


@pytest.fixture(scope="module")
def table3_one_seed():
    return table3.main(_args(seeds=1))


def test_table3_json_shape(table3_one_seed):
    r = table3_one_seed
    json.dumps(r)
    for key in ("table3", "table3_pivot_rover_origin", "paper", "ratio_to_paper", "seeds", "pivot", "why",
                "checks", "passed"):
        assert key in r
    assert r["pivot"] == "lrf" and r["seeds"] == 1
    for table in (r["table3"], r["table3_pivot_rover_origin"], r["ratio_to_paper"]):
        assert set(table) == set(CASES) and all(len(v) == 3 for v in table.values())
    assert r["lines"] == 86  # 75 -> 45 deg at 7 deg/s, one line per 50 ms


def test_table3_has_the_papers_character(table3_one_seed):
    t = table3_one_seed["table3"]
    for b in range(3):
        assert t["roll_only"][b] < t["pitch_only"][b] < t["pitch_and_roll"][b]
    # errors grow with the bound
    for case in CASES:
        assert t[case][0] < t[case][1] < t[case][2]


def test_table3_pivot_matters_for_roll(table3_one_seed):
    # About the ground origin a roll error moves points about 1.48 m x angle less than about the LRF,
    # whose Y_L axis points straight at the region: roll-only is several times smaller there.
    lrf = table3_one_seed["table3"]["roll_only"][0]
    origin = table3_one_seed["table3_pivot_rover_origin"]["roll_only"][0]
    assert origin < 0.5 * lrf


def test_table3_error_free_points_are_the_truth(table3_one_seed):
    # compensated with the true attitude, the estimator's points are the bench's hit points (1 mm ranges)
    assert table3_one_seed["error_free_vs_truth_mm"] < 1.0


def test_table3_same_seed_same_numbers():
    cfg = Table3Config(seeds=1, bounds_deg=(2.0,), tilt_from_deg=55.0, tilt_to_deg=45.0)
    a, b = table3.compute(cfg), table3.compute(cfg)
    assert a["tables"] == b["tables"]


def test_table3_config_is_checked():
    from estimator.errors import ConfigError
    with pytest.raises(ConfigError, match="seeds"):
        Table3Config(seeds=0)
    with pytest.raises(ConfigError, match="tilt_to_deg"):
        Table3Config(tilt_to_deg=10.0)


def _fake_fig9(unc1, comp1, unc2, comp2):
    def exp(unc, comp):
        return {"uncompensated_mm": unc, "compensated_mm": comp, "uncompensated_std_mm": 5.0,
                "compensated_std_mm": 2.0}
    return {"fig9": {"exp1": exp(unc1, comp1), "exp2": exp(unc2, comp2)},
            "attitude_ranges": {e: {"pitch_deg": [0.0, 1.0], "roll_deg": [-1.0, 0.0]}
                                for e in ("exp1", "exp2")},
            "seeds": 1}


def test_fig9_checks_follow_the_limits():
    assert all(fig9.checks_of(_fake_fig9(280.0, 18.0, 47.0, 22.0)["fig9"]).values())
    checks = fig9.checks_of(_fake_fig9(140.0, 26.0, 47.0, 22.0)["fig9"])
    assert not checks["exp1_compensated_le_25mm"] and not checks["exp1_uncompensated_ge_150mm"]
    assert checks["exp2_compensated_le_25mm"]


def test_fig9_chart_and_tables(tmp_path):
    fake = _fake_fig9(280.0, 18.0, 47.0, 22.0)
    fig, table4 = fig9.tables_text(fake)
    assert "exp1" in fig and "paper run2" in table4
    path = fig9.write_chart(fake, tmp_path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000


@pytest.mark.slow
def test_fig9_one_seed_has_the_papers_character():
    r = fig9.run(1)
    for exp in ("exp1", "exp2"):
        assert r["fig9"][exp]["compensated_mm"] < r["fig9"][exp]["uncompensated_mm"]
        assert set(r["fig9"][exp]) >= {"uncompensated_mm", "compensated_mm", "uncompensated_std_mm",
                                       "compensated_std_mm"}
    assert r["attitude_ranges"]["exp1"]["pitch_deg"][0] > 9.0
    assert r["passed"]


def test_fig5_short_run(tmp_path):
    r = fig5.run(1, tmp_path, duration_s=2.0)
    json.dumps(r)
    comp, unc = r["fig5"]["compensated"], r["fig5"]["uncompensated"]
    assert comp["n"] == unc["n"] > 1000
    assert comp["mean_mm"] < 5.0 < unc["mean_mm"]
    assert comp["height_mean_abs_mm"] < unc["height_mean_abs_mm"]
    for name in ("top", "birdseye"):
        data = Path(r["outputs"][name]).read_bytes()
        assert data[:4] == b"\x89PNG" and len(data) > 10000


def test_fig5_surface_height_is_the_terrain():
    # the start-level frame turned by yaw 90 deg: level X = 1 is world Y = 1 (world = level @ rot + origin)
    from bench.terrain.heightfield import make_terrain
    from estimator.geometry.frames import level_from_rover
    terrain = make_terrain("undulating", 3)
    rot = level_from_rover(0.0, 0.0, np.pi / 2).T
    origin = np.array([0.2, 0.0, 0.05])
    z = fig5.surface_height(terrain, np.array([[1.0, 0.0], [0.0, 2.0]]), rot, origin)
    expected = terrain.height_at(np.array([0.2, -1.8]), np.array([1.0, 0.0])) - 0.05
    assert z == pytest.approx(expected, abs=1e-12)
    assert np.ptp(terrain.height_at(np.linspace(-1, 1, 50), np.full(50, 2.0))) > 0.005  # not flat


def test_within_10mm_counts_a_flagged_line_as_outside():
    assert within_10mm(np.array([0.0, -9.9, 10.0, np.nan])) == 0.5
