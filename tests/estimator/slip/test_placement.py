"""Slip-aware mapping: moving lines placed by the matcher's positions around them (slip.placement)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.geometry.pairing import Attitude
from estimator.mapping.odometry import Pose
from estimator.mapping.pipeline import LineResult
from estimator.onboard.slip_stage import OnboardSlip
from estimator.slip.filter import SlipEstimate
from estimator.slip.placement import LinePlacer, PlacementConfig, place_all, placed_at, track_fit
from estimator.slip.travel import TravelConfig, TravelRecord
from estimator.slip.travel_estimate import TravelEstimate

DT = 0.05


def _line(k: int, t_s: float, y_odo: float, z_odo: float = 0.0, pitch: float = 0.0) -> LineResult:
    """A moving line at odometry position (0, y_odo, z_odo), its points a fixed shape about it."""
    shape = np.array([[-0.3, 0.6, -0.2], [0.0, 0.7, -0.25], [0.3, 0.6, -0.2]])
    pos = np.array([0.0, y_odo, z_odo])
    return LineResult(k, t_s, 0.8, Attitude(0.0, pitch, 0.0), Pose(t_s, tuple(pos), 0.0, y_odo),
                      shape, shape, np.arange(3), np.ones(3, bool), False)


def _record(k: int, t_s: float, y_m: float | None, sigma_m: float = 0.003,
            filter_m: float = math.nan) -> TravelRecord:
    """A travel record: the matcher's position (None: no estimate) and the filter's travel."""
    est = (TravelEstimate.invalid(t_s, "test") if y_m is None
           else TravelEstimate(t_s, y_m, math.nan, sigma_m, True))
    slip = SlipEstimate(t_s, 0.0, 0.1, 0.0, filter_m, math.isfinite(filter_m))
    return TravelRecord(k, t_s, est, 0.0, 0.05, slip)


def _slip_step_drive(n: int = 200, v: float = 0.05, seed: int = 0):
    """Lines, records, truth and filter positions: slip steps 0 -> 0.8 at 3 s, the matcher 3 mm noisy."""
    rng = np.random.default_rng(seed)
    t = 10.0 + DT * np.arange(n)
    slip = np.where(t - t[0] > 3.0, 0.8, 0.0)
    truth = np.cumsum(v * DT * (1.0 - slip))
    odo = v * DT * np.arange(1, n + 1)
    lag = np.clip(t - t[0] - 3.0, 0.0, 1.0) * (1.0 - np.clip(t - t[0] - 4.0, 0.0, 1.0))
    filt = truth + 0.8 * v * lag  # a filter that finds the jump after 1 s and its position 1 s later
    y = truth + rng.normal(0.0, 0.003, n)
    pairs = [(_line(k, t[k], odo[k]), _record(k, t[k], y[k], 0.003, filt[k])) for k in range(n)]
    return pairs, truth, filt


def test_track_fit_recovers_a_line_resists_an_outlier_and_refuses_too_few():
    cfg = PlacementConfig()
    t = np.arange(11) * DT
    y = 0.1 + 0.05 * t
    y0, s0 = track_fit(t, y, np.full(11, 0.003), t[5], cfg)
    assert y0 == pytest.approx(y[5], abs=1e-9) and 0.0 < s0 < 0.003
    bad = y.copy()
    bad[5] += 0.05
    assert abs(track_fit(t, bad, np.full(11, 0.003), t[5], cfg)[0] - y[5]) < 0.004
    assert track_fit(t[:2], y[:2], np.full(2, 0.003), t[0], cfg) is None
    assert track_fit(t, np.full(11, np.nan), np.full(11, 0.003), t[5], cfg) is None
    # a stated sigma weights the line: the 10x less certain points pull the fit less
    s = np.full(11, 0.003)
    s[:5] = 0.03
    wide = y + np.where(np.arange(11) < 5, 0.02, 0.0)
    assert abs(track_fit(t, wide, s, t[8], cfg)[0] - y[8]) < 0.003


def test_placement_follows_the_matcher_where_the_filter_lags():
    pairs, truth, filt = _slip_step_drive()
    out = place_all(pairs, np.zeros(3))
    y = np.array([r.pose.position[1] for r in out])
    assert len(out) == len(pairs) and [r.index for r in out] == list(range(len(pairs)))
    assert np.max(np.abs(filt - truth)) > 0.03
    assert np.max(np.abs(y - truth)) < 0.008
    assert np.sqrt(np.mean((y - truth) ** 2)) < 0.003
    sig = np.array([r.travel_sigma_m for r in out])
    assert np.isfinite(sig).all() and np.median(sig) < 0.003
    shift = out[50].points_compensated - pairs[50][0].points_compensated
    assert np.allclose(shift, shift[0])  # the line keeps its shape


def test_streaming_places_after_the_window_and_matches_the_batch():
    pairs, _, _ = _slip_step_drive(n=60)
    cfg = PlacementConfig(half_window_s=0.3)
    placer = LinePlacer(np.zeros(3), cfg)
    got = []
    for k, (line, rec) in enumerate(pairs):
        ready = placer.add(line, rec)
        assert all(r.t_s < rec.t_s - cfg.half_window_s + 1e-9 for r in ready)
        got.extend(ready)
        assert len(got) + placer.waiting == k + 1
    got.extend(placer.flush())
    batch = place_all(pairs, np.zeros(3), cfg)
    assert [r.pose.position for r in got] == [r.pose.position for r in batch]
    assert placer.waiting == 0 and placer.stats["fitted"] == len(pairs)


def test_without_estimates_the_filter_then_the_odometry_places_the_line():
    t = 10.0 + DT * np.arange(10)
    only_filter = [(_line(k, t[k], 0.01 * k), _record(k, t[k], None, filter_m=0.005 * k)) for k in range(10)]
    out = place_all(only_filter, np.zeros(3))
    assert [r.pose.position[1] for r in out] == pytest.approx([0.005 * k for k in range(10)])
    nothing = [(_line(k, t[k], 0.01 * k), _record(k, t[k], None)) for k in range(10)]
    out = place_all(nothing, np.zeros(3))
    assert [r.pose.position[1] for r in out] == pytest.approx([0.01 * k for k in range(10)])
    assert all(math.isnan(r.travel_sigma_m) for r in out)


def test_height_follows_the_placed_track_not_the_commanded_travel():
    """Climbing 3 deg at slip 0.5: odometry climbs by the commanded travel, the placed line by the true."""
    pitch, n, v = math.radians(3.0), 80, 0.05
    t = 10.0 + DT * np.arange(n)
    cmd = v * DT * np.arange(n)
    true_y = 0.5 * cmd
    pairs = [(_line(k, t[k], cmd[k] * math.cos(pitch), cmd[k] * math.sin(pitch), pitch),
              _record(k, t[k], true_y[k])) for k in range(n)]
    out = place_all(pairs, np.zeros(3))
    z = np.array([r.pose.position[2] for r in out])
    assert np.allclose(z, true_y * math.tan(pitch), atol=1e-6)
    assert cmd[-1] * math.sin(pitch) - z[-1] > 0.004  # what odometry would have lifted it by


def test_placed_at_moves_along_the_heading():
    line = _line(0, 10.0, 0.2)
    line = LineResult(0, 10.0, 0.8, line.attitude, Pose(10.0, (0.0, 0.2, 0.0), math.pi / 2, 0.2),
                      line.local_compensated, line.local_uncompensated, line.steps, line.valid, False)
    out = placed_at(line, 0.5, 0.002, np.zeros(3))  # heading -X (yaw 90 deg): along = -x
    assert out.pose.position[0] == pytest.approx(-0.5) and out.travel_sigma_m == 0.002


@pytest.mark.parametrize("field,value", [("half_window_s", 0.0), ("half_window_s", -1.0), ("min_lines", 1),
                                         ("sigma_floor_m", 0.0), ("huber_k", float("nan"))])
def test_placement_config_refuses_bad_values(field, value):
    with pytest.raises(ConfigError, match=field):
        PlacementConfig(**{field: value})


def test_onboard_slip_keeps_line_order_across_the_placer():
    """A reference line (a new reference) goes out after the moving lines still waiting; none is lost."""
    slip = OnboardSlip(TravelConfig())
    slip.stage = type("Stage", (), {"origin": np.zeros(3), "records": []})()
    pairs, _, _ = _slip_step_drive(n=30)
    out = []
    for line, rec in pairs:
        out += slip.lines("moving", line, rec)
    assert len(out) < 30
    slip.new_reference()
    ref = _line(99, 20.0, 0.0)
    out += slip.lines("reference", ref, None)
    out += slip.flush()
    assert [p for p, _ in out] == ["moving"] * 30 + ["reference"]
    assert [r.index for _, r in out] == [*range(30), 99]
