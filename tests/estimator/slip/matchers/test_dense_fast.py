"""The dense matcher's fast path: the batched fit over the cell table gives the oracle's answers."""

import dataclasses

import numpy as np
import pytest

from estimator.slip.matchers.dense import DenseConfig
from estimator.slip.matching import get_matcher
from scenarios.runners.synthetic_lines import matched_lines
from tests.estimator.slip.matchers.dense_reference import ReferenceDense


def _estimates(matcher, cases):
    out = []
    for rm, line, prior in cases:
        e = matcher.match(line, rm, prior)
        att = e.attitude
        out.append([e.y_m, e.sigma_m, e.z_m, *(dataclasses.astuple(att) if att else [np.nan] * 7)]
                   if e.valid else [np.nan] * 10)
    return np.array(out, dtype=float)


@pytest.fixture(scope="module")
def random_lines():
    """Seeded lines on three random terrains: +-1 deg attitude error, 3 mm noise, prior 10 cm off."""
    cases = []
    for seed in (31, 32, 33):
        rm, lines = matched_lines(300 + seed, seed, 12, 0.002, 0.003, 1.0, 0.1)
        cases += [(rm, line, prior) for line, prior, _ in lines]
    return cases


@pytest.mark.parametrize("config", [DenseConfig(), DenseConfig(starts=3, coarse_yaws=3, iterations=12),
                                    DenseConfig(map_height_error_m=0.0, min_points=300)])
def test_fast_dense_matcher_gives_the_oracles_estimates(random_lines, config):
    fast = _estimates(get_matcher("dense", config), random_lines)
    ref = _estimates(ReferenceDense(config), random_lines)
    assert np.array_equal(np.isnan(fast), np.isnan(ref))
    assert np.isfinite(fast[:, 0]).sum() >= 0.5 * len(random_lines)
    assert np.allclose(fast, ref, rtol=1e-9, atol=1e-10, equal_nan=True), np.nanmax(np.abs(fast - ref))


def test_fast_fit_attitude_gives_the_oracles_fit(random_lines):
    fast, ref = get_matcher("dense"), ReferenceDense()
    for rm, line, prior in random_lines[::6]:
        a, b = fast.fit_attitude(line, rm, prior), ref.fit_attitude(line, rm, prior)
        assert (a is None) == (b is None)
        if a is not None:
            assert np.allclose(dataclasses.astuple(a), dataclasses.astuple(b), rtol=1e-9, atol=1e-10)


def test_batched_fit_fails_and_freezes_each_start_as_the_oracle_does():
    """Starts that lose their points off a cropped map fail alone; the others end where they would."""
    import math

    from estimator.slip.matchers.dense_fit import fit_starts
    from estimator.slip.matching import valid_points
    from estimator.slip.reference.refmap import smooth_line

    rm, lines = matched_lines(341, 41, 3, 0.002, 0.003, 1.0)
    line, prior, y_true = lines[-1]
    pts = smooth_line(valid_points(line, DenseConfig()), 9)
    far = float(np.quantile(pts[:, 1], 0.9)) + y_true
    rm.grid = np.where(rm.gy[None, :] > far, np.nan, rm.grid)  # the map ends under the line's far tenth
    on_at_truth = int(rm.covers(pts[:, 0] + prior.x_m, pts[:, 1] + y_true).sum())
    cfg = DenseConfig(min_points=on_at_truth - 10)  # a start 4 cm or more forward loses too many
    z_prior = prior.z_m + 0.5 * prior.d_cmd_m * math.tan(line.pitch_rad)
    starts = [(y_true + dy, prior.z_m, 0.0) for dy in (-0.03, 0.0, 0.08, 0.3, 0.01)]
    fast = fit_starts(pts, rm.cells, prior.x_m, starts, z_prior, cfg)
    oracle = ReferenceDense(cfg)
    ref = [oracle._refine(pts, rm, prior, st, z_prior) for st in starts]
    assert [f is None for f in fast] == [r is None for r in ref]
    assert any(f is None for f in fast) and sum(f is not None for f in fast) >= 2
    for f, r in zip(fast, ref, strict=True):
        if f is not None:
            assert np.allclose(f[1], r[1], rtol=0, atol=1e-10)
            assert np.allclose(f[0], r[0], rtol=1e-9) and np.isclose(f[3], r[3], rtol=1e-9)
            assert np.allclose(f[4], r[4], rtol=1e-7, atol=1e-14)
            assert np.array_equal(np.isnan(f[5]), np.isnan(r[5]))
