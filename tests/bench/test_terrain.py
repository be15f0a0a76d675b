"""Terrain generators: determinism, registry errors, slopes, protrusions, sand box, ramp, mesh."""

import dataclasses

import numpy as np
import pybullet as p
import pytest

from bench.terrain.heightfield import make_terrain, terrain_kinds
from bench.terrain.kinds import SANDBOX_M, ramp_board
from estimator.errors import ConfigError


@pytest.fixture(scope="module")
def undulating():
    return make_terrain("undulating", 7)


def test_registry_lists_kinds_and_rejects_unknown():
    assert {"flat", "undulating", "sandbox", "exp1_ramp"} <= set(terrain_kinds())
    with pytest.raises(ConfigError, match=r"flat.*sandbox"):
        make_terrain("moon", 0)
    with pytest.raises(ConfigError, match="bumpiness"):
        make_terrain("flat", 0, bumpiness=3)
    with pytest.raises(ConfigError, match="max_slope_deg"):
        make_terrain("undulating", 0, max_slope_deg=-1)


@pytest.mark.parametrize("kind", ["undulating", "sandbox", "exp1_ramp"])
def test_same_seed_same_heights_other_seed_differs(kind):
    a, b, c = make_terrain(kind, 3), make_terrain(kind, 3), make_terrain(kind, 4)
    assert np.array_equal(a.z, b.z)
    assert not np.array_equal(a.z, c.z)


def test_grid_spacing_and_extent():
    t = make_terrain("flat", 0)
    assert 0.02 <= t.resolution_m <= 0.03
    assert t.xs[0] <= -4 and t.xs[-1] >= 4 and t.ys[0] <= -1.0 and t.ys[-1] >= 8.0
    assert np.all(t.z == 0)


def test_height_at_is_bilinear_on_grid():
    t = make_terrain("sandbox", 1)
    ix, iy = 150, 120
    assert t.height_at(t.xs[ix], t.ys[iy]) == pytest.approx(t.z[iy, ix])
    xm, ym = (t.xs[ix] + t.xs[ix + 1]) / 2, (t.ys[iy] + t.ys[iy + 1]) / 2
    expected = t.z[iy:iy + 2, ix:ix + 2].mean()
    assert t.height_at(np.array([xm]), np.array([ym]))[0] == pytest.approx(expected)


def test_undulation_slope_bounded(undulating):
    base = undulating.features["base_z"]
    gy, gx = np.gradient(base, undulating.resolution_m)
    slope = np.degrees(np.arctan(np.hypot(gx, gy))).max()
    assert 3.0 < slope <= 5.0
    flatter = make_terrain("undulating", 7, max_slope_deg=2.0).features["base_z"]
    gy, gx = np.gradient(flatter, undulating.resolution_m)
    assert np.degrees(np.arctan(np.hypot(gx, gy))).max() <= 2.0


def test_protrusions_in_range_and_out_of_lanes(undulating):
    t = undulating
    bump = t.z - t.features["base_z"]
    rocks = t.features["protrusions"]
    assert len(rocks) == 6
    X, Y = np.meshgrid(t.xs, t.ys)
    for x, y, _, rad in rocks:
        near = (X - x) ** 2 + (Y - y) ** 2 <= rad**2
        height = bump[near].max()
        assert 0.1 <= height <= 0.3
        assert -2 <= x <= 2 and 1 <= y <= 5
    lane = (np.abs(X) < 0.5) & (Y < 2.0)
    assert np.all(bump[lane] == 0)
    assert bump[(np.abs(X) <= 2) & (Y >= 1) & (Y <= 5)].max() >= 0.1


def test_sandbox_floor_level_and_sand_rough():
    t = make_terrain("sandbox", 2)
    X, Y = np.meshgrid(t.xs, t.ys)
    assert np.all(t.z[Y < 0.9] == 0)
    x0, x1, y0, y1 = SANDBOX_M
    inner = (np.abs(X - (x0 + x1) / 2) < (x1 - x0) / 2 - 0.1)
    inner &= np.abs(Y - (y0 + y1) / 2) < (y1 - y0) / 2 - 0.1
    sand = t.z[inner]
    assert 0.004 < sand.std() < 0.05
    assert 0.04 < np.abs(sand).max() < 0.15
    step = np.abs(np.diff(t.z, axis=1))[inner[:, 1:] & inner[:, :-1]]
    assert step.max() < 0.03


def test_exp1_board_geometry():
    board = ramp_board(9.5, 11.0, 0.2)
    assert np.degrees(np.arctan(board["slope"])) == pytest.approx(6.0, abs=0.1)
    assert board["y_end_m"] < 0.9
    t = make_terrain("exp1_ramp", 2)
    assert t.height_at(0.27, 0.1) == pytest.approx(board["z_at_y0_m"] + 0.1 * board["slope"], abs=1e-9)
    assert t.height_at(-0.27, 0.1) == pytest.approx(t.height_at(0.27, 0.1))
    assert t.height_at(0.0, 0.1) == 0.0 and t.height_at(0.27, -0.8) == 0.0
    assert np.array_equal(t.z[t.ys >= 0.9], make_terrain("sandbox", 2).z[t.ys >= 0.9])


def test_mesh_matches_grid_under_rays(undulating):
    cid = p.connect(p.DIRECT)
    try:
        body = undulating.add_to(cid)
        rng = np.random.default_rng(0)
        x, y = rng.uniform(-3.9, 3.9, 300), rng.uniform(-1.4, 8.4, 300)
        hits = p.rayTestBatch(np.column_stack([x, y, np.full(300, 3.0)]).tolist(),
                              np.column_stack([x, y, np.full(300, -3.0)]).tolist(), physicsClientId=cid)
        assert {h[0] for h in hits} == {body}
        z_ray = np.array([h[3][2] for h in hits])
        assert np.abs(z_ray - undulating.height_at(x, y)).max() < 0.02
        assert np.median(np.abs(z_ray - undulating.height_at(x, y))) < 1e-3
    finally:
        p.disconnect(cid)


def test_the_declared_ramp_ranges_keep_the_board_out_of_the_sand_box():
    from bench.terrain.kinds import Exp1RampParams

    fields = {f.name: f.metadata["spec"].schema for f in dataclasses.fields(Exp1RampParams)}
    lo = {k: fields[k]["minimum"] for k in ("start_pitch_deg", "end_pitch_deg", "travel_m")}
    hi = {k: fields[k]["maximum"] for k in lo}
    for th0 in (lo["start_pitch_deg"], hi["start_pitch_deg"]):
        for th1 in (th0, hi["end_pitch_deg"]):
            assert ramp_board(th0, th1, hi["travel_m"])["y_end_m"] < SANDBOX_M[2]
