"""The measured noise factor and sigma floor (estimator.slip.noise_scale) on errors of known statistics."""

import math

import numpy as np
import pytest

from estimator.slip.noise_scale import NoiseScale, SigmaFloor


def factor(u):
    """The factor NoiseScale reaches on normalised innovations (20-line blocks, median of 60)."""
    n = NoiseScale(block_lines=20, blocks=60, prior=1.0, max_factor=25.0, min_blocks=3)
    for v in u:
        n.add(float(v))
    return n.factor


def test_white_errors_of_the_stated_sigma_give_one():
    rng = np.random.default_rng(0)
    assert factor(rng.normal(0.0, 1.0, 1200)) < 1.8  # 30 seeds: at most 1.65


def test_errors_three_times_the_stated_sigma_give_about_nine():
    rng = np.random.default_rng(1)
    assert 3.5 < factor(rng.normal(0.0, 3.0, 1200)) < 18.0  # 30 seeds: 3.97 .. 16.2


def test_errors_correlated_over_a_second_raise_the_factor():
    """AR(1) with lag-1 correlation 0.8: the variance of a 20-line mean is about 9 times the white one."""
    rng = np.random.default_rng(2)
    e = np.zeros(1200)
    for i in range(1, 1200):
        e[i] = 0.8 * e[i - 1] + rng.normal(0.0, math.sqrt(1 - 0.64))
    assert factor(e) > 2.5  # 30 seeds: at least 3.27


def test_prior_holds_until_enough_blocks_and_the_factor_is_clamped():
    n = NoiseScale(block_lines=10, blocks=20, prior=2.0, max_factor=5.0, min_blocks=3)
    for _ in range(29):
        n.add(100.0)
    assert n.factor == 2.0  # two blocks in
    n.add(100.0)
    assert n.factor == 5.0
    n.add(math.nan)  # skipped
    with pytest.raises(ValueError, match="prior"):
        NoiseScale(block_lines=10, blocks=20, prior=0.5, max_factor=5.0)


def floor_of(sigma_m, extra_m, n=400, prior_m=0.003, seed=0):
    """The floor SigmaFloor fits to lines of stated sigma_m whose true error std is hypot(sigma, extra)."""
    rng = np.random.default_rng(seed)
    f = SigmaFloor(window=400, every=20, prior_m=prior_m, max_m=0.02, min_lines=40)
    for _ in range(n):
        f.add(rng.normal(0.0, math.hypot(sigma_m, extra_m)), sigma_m**2, sigma_m)
    return f.floor_m


def test_honest_sharp_fits_give_no_floor():
    assert floor_of(0.0015, 0.0) < 0.001  # 30 seeds: at most 0.0009


def test_sharp_fits_that_are_off_give_their_floor():
    assert 0.0033 < floor_of(0.0015, 0.004) < 0.0052  # 30 seeds: 0.0036 .. 0.0047


def test_the_prior_floor_holds_without_sharp_fits():
    assert floor_of(0.012, 0.0) == 0.003
    assert floor_of(0.0015, 0.0, n=30) == 0.003  # too few sharp lines yet
    with pytest.raises(ValueError, match="prior_m"):
        SigmaFloor(window=400, every=20, prior_m=0.05, max_m=0.02, min_lines=40)
