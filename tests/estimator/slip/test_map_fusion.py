"""Moving lines fused into the reference map: the weighted move, the gate, the nodes hit, the cell table."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from estimator.onboard.config import config_from_dict
from estimator.onboard.slip_stage import travel_config
from estimator.slip.map_fusion import FusionGate, MapFusion, MapFusionConfig, fusion_reason
from estimator.slip.reference.grid_cells import GridCells
from estimator.slip.reference.refmap import ReferenceMap
from estimator.slip.travel import TravelConfig
from estimator.slip.travel_estimate import AttitudeFit, TravelEstimate
from tests.estimator.slip.reference.test_grid_cells import _holey_map
from tests.estimator.slip.test_travel import _run

CFG = MapFusionConfig(enabled=True, ahead_m=0.0, smooth_points=0)
OK_GATE = FusionGate(d_cmd_m=0.01, innovation_sigmas=0.5, rejected=False, quiet=True, filter_y_m=0.01,
                     filter_sigma_m=0.001)


def _map() -> ReferenceMap:
    """A standing map of a smooth surface, 1 cm cells, x in [-1, 1], y in [0.5, 3]."""
    xs = np.linspace(-1.0, 1.0, 201)
    lines = [np.c_[xs, np.full(xs.size, y), 0.1 * np.sin(3 * xs) + 0.05 * np.cos(5 * y)]
             for y in np.arange(0.5, 3.0, 0.01)]
    return ReferenceMap.from_lines(lines)


def _estimate(y_m=0.01, sigma_m=0.002, valid=True) -> TravelEstimate:
    """A dense match at y_m with no attitude correction and height 0."""
    att = AttitudeFit(0.0, 0.0, 0.0, 1e-3, 1e-3, 1e-3, 0.0)
    return TravelEstimate(0.0, y_m, y_m, sigma_m, valid, "", 0.0, att)


def _row(m: ReferenceMap, y: float, offset_m: float) -> np.ndarray:
    """Points on the grid nodes x in [-0.5, 0.5] at y, offset_m above the map."""
    x = np.round(np.linspace(-0.5, 0.5, 101), 6)
    return np.c_[x, np.full(x.size, y), m.height(x, np.full(x.size, y)) + offset_m]


def test_a_line_with_a_known_offset_moves_its_nodes_by_the_weighted_amount():
    m = _map()
    before = np.array(m.grid)
    fusion = MapFusion(m, CFG)
    fusion.fuse(_row(m, 1.5, 0.004), sigma_y_m=0.0, rover_y_m=0.0)
    w0, w = 1 / CFG.map_sigma_m ** 2, 1 / CFG.point_sigma_m ** 2
    moved = m.grid - before
    j = int(np.argmin(np.abs(m.gy - 1.5)))
    i = np.flatnonzero(np.abs(m.gx) <= 0.5 + 1e-9)
    np.testing.assert_allclose(moved[i, j], w / (w0 + w) * 0.004, rtol=1e-9)
    assert np.count_nonzero(np.nan_to_num(moved)) == i.size


def test_each_nodes_fused_weight_is_capped():
    m = _map()
    before = np.array(m.grid)
    fusion = MapFusion(m, dataclasses.replace(CFG, weight_cap=2.0, disagree_sigmas=100.0))
    pts = _row(m, 1.5, 0.004)
    for _ in range(200):  # 200 x (9 / 4) times the standing weight, capped at 2
        fusion.fuse(pts, 0.0, 0.0)
    j = int(np.argmin(np.abs(m.gy - 1.5)))
    i = int(np.argmin(np.abs(m.gx)))
    assert m.grid[i, j] - before[i, j] == pytest.approx(2.0 / 3.0 * 0.004, rel=1e-6)


def test_a_fused_mean_far_from_the_standing_height_keeps_the_standing_height():
    m = _map()
    before = np.array(m.grid)
    MapFusion(m, CFG).fuse(_row(m, 1.5, 0.05), sigma_y_m=0.0, rover_y_m=0.0)
    np.testing.assert_array_equal(m.grid, before)


@pytest.mark.parametrize(("est", "gate", "why"), [
    (_estimate(valid=False), OK_GATE, "no fitted pose"),
    (_estimate(sigma_m=0.02), OK_GATE, "match not confident"),
    (_estimate(), dataclasses.replace(OK_GATE, rejected=True), "inconsistent with the slip filter"),
    (_estimate(), dataclasses.replace(OK_GATE, innovation_sigmas=4.0), "inconsistent with the slip filter"),
    (_estimate(y_m=0.05), OK_GATE, "inconsistent with the odometry"),
    (_estimate(), dataclasses.replace(OK_GATE, quiet=False), "a slip jump or new lock nearby"),
])
def test_a_flagged_or_inconsistent_line_changes_nothing(est, gate, why):
    m = _map()
    before = np.array(m.grid)
    fusion = MapFusion(m, CFG)
    pts = _row(m, 1.5, 0.002)
    assert fusion_reason(est, gate, CFG) == why
    assert not fusion.consider(pts, est, 0.0, gate)
    np.testing.assert_array_equal(m.grid, before)
    assert fusion.skipped == {why: 1}


def test_a_confident_line_ahead_updates_only_the_cells_it_hits():
    m = _map()
    before = np.array(m.grid)
    fusion = MapFusion(m, dataclasses.replace(CFG, ahead_m=0.3))
    rng = np.random.default_rng(4)
    x = rng.uniform(-0.3, 0.3, 200)
    y = np.where(np.arange(200) < 100, 1.513, 0.2)  # half the line behind the rover (y < 1.0 + 0.3)
    pts = np.c_[x, y - 1.0, m.height(x, y) + 0.001]  # about the rover, placed at the filter's y = 1.0
    assert fusion.consider(pts, _estimate(), 0.0, dataclasses.replace(OK_GATE, filter_y_m=1.0))
    changed = np.isfinite(before) & (m.grid != before)
    hit = np.zeros(changed.shape, bool)
    fx, fy = (x[:100] - m.gx[0]) / 0.01, (y[:100] - m.gy[0]) / 0.01
    for di in (0, 1):
        for dj in (0, 1):
            hit[np.floor(fx).astype(int) + di, np.floor(fy).astype(int) + dj] = True
    np.testing.assert_array_equal(changed, hit)
    fresh = GridCells(m.grid, float(m.gx[0]), float(m.gy[0]), 0.01)
    qx, qy = rng.uniform(-1.1, 1.1, 5000), rng.uniform(0.4, 3.1, 5000)
    ox, oy = fresh.offsets(0.0, 0.0)
    k = fresh.fractions(qx / 0.01 + ox, qy / 0.01 + oy)
    for a, b in zip(m.cells.height_grad(*k), fresh.height_grad(*k), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_local_cell_update_equals_a_rebuild(seed):
    rm = _holey_map(seed)
    rng = np.random.default_rng(seed)
    block = np.array(rm.grid[10:20, 30:45]) + rng.normal(0, 0.003, (10, 15))
    block[rng.random(block.shape) < 0.1] = np.nan
    rm.set_nodes(10, 30, block)
    fresh = GridCells(rm.grid, float(rm.gx[0]), float(rm.gy[0]), 0.01)
    np.testing.assert_array_equal(rm.cells._coef, fresh._coef)
    np.testing.assert_array_equal(rm.cells._ok, fresh._ok)
    assert not rm.grid.flags.writeable


def test_the_travel_stage_fuses_confident_lines_ahead_and_still_tracks():
    config = dataclasses.replace(TravelConfig(), map_fusion=MapFusionConfig(enabled=True))
    stage, recs, truth = _run(lambda t: 0.0, config=config)
    assert stage.fusion is not None and stage.fusion.fused_lines > 10
    changed = np.isfinite(stage.fusion.standing) & (stage.refmap.grid != stage.fusion.standing)
    rows = np.flatnonzero(changed.any(axis=0))
    assert stage.refmap.gy[rows].min() >= truth[0] + MapFusionConfig().ahead_m - 0.01
    y = np.array([r.travel.y_m for r in recs])
    ok = np.array([r.travel.valid for r in recs])
    assert np.sqrt(np.mean((y - truth)[ok] ** 2)) < 0.005


def test_the_onboard_option_turns_fusion_on_and_is_off_by_default():
    base = {"lrf": {"url": "loop://"}, "can": {"interface": "virtual", "channel": "x"},
            "output": {"dir": "o"}}
    on = config_from_dict({**base, "slip": {"enabled": True, "map_fusion": True}}, "test")
    off = config_from_dict({**base, "slip": {"enabled": True}}, "test")
    assert travel_config(on).map_fusion.enabled
    assert not travel_config(off).map_fusion.enabled
