"""Matchers M-1, M-2 and dense on synthetic terrain: accuracy, robustness, flagged no-estimates."""

import dataclasses

import numpy as np
import pytest

from bench.terrain.analytic import AnalyticTerrain, pose_on
from estimator.errors import ConfigError
from estimator.slip.matchers.dense import DenseConfig
from estimator.slip.matchers.paper import FeatureMatchConfig
from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.reference.refmap import LevelLine, ReferenceMap
from scenarios.runners.synthetic_lines import Sensor, reference_lines, scan_line, truth_offset

NOISE_M = 0.002


def _world(seed, noise=NOISE_M, terrain=None):
    ter = terrain or AnalyticTerrain.random(100 + seed)
    p0 = pose_on(ter, 0.0, 0.0)
    rng = np.random.default_rng(seed)
    return ter, p0, ReferenceMap.from_lines(reference_lines(ter, p0, rng, Sensor(noise)))


@pytest.fixture(scope="module")
def worlds():
    return [_world(s) for s in range(2)]


def _errors(world, matchers, sensor, n=20, tilt_deg=(40, 60), prior_off=0.0, seed=0):
    ter, p0, rm = world
    rng = np.random.default_rng(seed)
    out = {k: [] for k in matchers}
    for i in range(n):
        pose = pose_on(ter, 0.0, 0.01 * i)
        tilt = np.deg2rad(rng.uniform(*tilt_deg))
        line = scan_line(ter, pose, tilt, rng, sensor)
        tru = truth_offset(pose, p0)
        prior = MatchPrior(tru[1] - 0.001 + prior_off, 0.001, 0.0, tru[2])
        for k, m in matchers.items():
            e = m.match(line, rm, prior)
            out[k].append(e.y_m - tru[1] if e.valid else np.nan)
    return {k: np.array(v) for k, v in out.items()}


def _rmse(e):
    return float(np.sqrt(np.nanmean(e**2)))


def test_noise_free_lines_are_located_exactly():
    world = _world(7, noise=0.0)
    ms = {k: get_matcher(k) for k in ("M1", "M2", "dense")}
    err = _errors(world, ms, Sensor(0.0), n=8)
    assert np.nanmax(np.abs(err["dense"])) < 0.005
    assert np.nanmedian(np.abs(err["M2"])) < 0.005
    assert np.nanmedian(np.abs(err["M1"])) < 0.01


def test_more_features_help_m2_and_ten_is_enough(worlds):
    ms = {n: get_matcher("M2", FeatureMatchConfig(n_features=n, attitude_error_deg=0.3)) for n in (2, 10, 20)}
    errs = {n: [] for n in ms}
    for w in worlds:
        for n, e in _errors(w, ms, Sensor(0.005, 0.2), n=20).items():
            errs[n].append(e)
    r = {n: _rmse(np.concatenate(v)) for n, v in errs.items()}
    assert r[10] < r[2]
    assert abs(r[2] - r[10]) > abs(r[10] - r[20])


def _tilt_rmse(worlds, name, tilt_deg):
    ms = {name: get_matcher(name)}
    return _rmse(np.concatenate(
        [_errors(w, ms, Sensor(NOISE_M, 1.0), n=12, tilt_deg=tilt_deg)[name] for w in worlds]))


def test_error_grows_with_tilt_for_m2(worlds):
    assert _tilt_rmse(worlds, "M2", (68, 70)) > _tilt_rmse(worlds, "M2", (40, 42))


def test_dense_fits_the_pitch_error_on_far_lines(worlds):
    """Measured: dense 2.4 mm vs M-2 179 mm at 68-70 deg (the z prior pins the pitch error's Z offset)."""
    dense, m2 = _tilt_rmse(worlds, "dense", (68, 70)), _tilt_rmse(worlds, "M2", (68, 70))
    assert dense < 0.005
    assert dense < 0.1 * m2


def test_dense_beats_m2_with_attitude_error_and_a_prior_15_cm_off(worlds):
    ms = {"M2": get_matcher("M2"), "dense": get_matcher("dense")}
    err = {k: [] for k in ms}
    for w in worlds:
        for k, e in _errors(w, ms, Sensor(NOISE_M, 1.0), n=20, prior_off=0.15).items():
            err[k].append(e)
    dense, m2 = np.concatenate(err["dense"]), np.concatenate(err["M2"])
    assert np.isfinite(dense).all()
    assert _rmse(dense) < 0.25 * _rmse(m2)
    assert _rmse(dense) < 0.010
    assert np.mean(np.abs(dense) < 0.010) >= 0.85


def _line(points, **kw):
    return LevelLine(1.0, points, np.deg2rad(50), **kw)


@pytest.mark.parametrize("name", ["M1", "M2", "dense"])
def test_bad_input_is_flagged(worlds, name):
    ter, _, rm = worlds[0]
    m = get_matcher(name)
    good = scan_line(ter, pose_on(ter, 0.0, 0.0), np.deg2rad(50), np.random.default_rng(1), Sensor(0.0))
    prior = MatchPrior(0.0, 0.001)
    cases = {
        "attitude changed": dataclasses.replace(good, attitude_steady=False),
        "too few valid points": _line(np.full((761, 3), np.nan)),
        "out of range": _line(np.where(np.arange(761)[:, None] == 5, 1e6, good.points)),
        "non-finite": dataclasses.replace(good, pitch_rad=float("nan")),
        "does not cover": _line(good.points + np.array([40.0, 0.0, 0.0]) * 0 + np.array([0, -20.0, 0])),
    }
    for reason, line in cases.items():
        est = m.match(line, rm, prior)
        assert not est.valid and reason in est.reason, (reason, est.reason)
        assert np.isnan(est.y_m) and np.isnan(est.d_m) and np.isnan(est.sigma_m)
    assert m.match(good, rm, prior).valid


@pytest.mark.parametrize("terrain", [AnalyticTerrain.flat(), AnalyticTerrain.flat(sy=0.05)])
def test_dense_flags_degenerate_terrain(terrain):
    ter, _, rm = _world(0, terrain=terrain)
    line = scan_line(ter, pose_on(ter, 0.0, 0.02), np.deg2rad(50), np.random.default_rng(2), Sensor(NOISE_M))
    est = get_matcher("dense").match(line, rm, MatchPrior(0.0, 0.02))
    assert not est.valid and "degenerate" in est.reason


def test_travel_follows_equation_3(worlds):
    ter, _, rm = worlds[0]
    pose = pose_on(ter, 0.0, 0.05)
    line = scan_line(ter, pose, np.deg2rad(50), np.random.default_rng(3), Sensor(0.0))
    est = get_matcher("dense").match(line, rm, MatchPrior(0.02, 0.03))
    assert est.valid
    assert est.d_m == pytest.approx((est.y_m - 0.02) / np.cos(line.pitch_rad))
    assert est.sigma_m > 0


def test_registry_and_config_errors():
    with pytest.raises(ConfigError, match="dense"):
        get_matcher("M3")
    with pytest.raises(ConfigError, match="n_features"):
        FeatureMatchConfig(n_features=3)
    with pytest.raises(ConfigError, match="coarse_step_m"):
        DenseConfig(coarse_step_m=0.0)
    with pytest.raises(ConfigError, match=r"DenseConfig: min_coverage: 1.5 is out of range; allowed 0 <"):
        DenseConfig(min_coverage=1.5)
    with pytest.raises(ConfigError, match=r"'M2' takes a FeatureMatchConfig, got DenseConfig"):
        get_matcher("M2", DenseConfig())


def test_common_settings_are_declared_once():
    """Each matcher's config extends MatchConfig: a common default is the same for every matcher."""
    from dataclasses import fields

    from estimator.slip.matching import MatchConfig

    common = {f.name: f.default for f in fields(MatchConfig)}
    for cls in (FeatureMatchConfig, DenseConfig):
        assert issubclass(cls, MatchConfig)
        own = {f.name: f.default for f in fields(cls) if f.name in common}
        assert own == common, cls.__name__


def test_dense_solutions_are_compared_on_the_points_both_cover():
    from estimator.slip.matchers.dense import DenseConfig, _best

    cfg = DenseConfig()
    n = 100
    good = np.full(n, 1e-3)  # fits every point well
    shifted = np.full(n, 2e-3)  # fits worse wherever both solutions see the ground...
    shifted[:30] = np.nan  # ...and lost its worst points off the map: its own mean would be lower
    good[:30] = 0.5
    sols = [((float(np.nanmean(c)), 0.0, 1e-6), i, 0, 0, 0, c) for i, c in enumerate((good, shifted))]
    assert np.nanmean(shifted) < np.nanmean(good)
    assert _best(sols, cfg)[1] == 0
