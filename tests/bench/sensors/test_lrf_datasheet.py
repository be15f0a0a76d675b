"""The datasheet sensor on synthetic lines (no PyBullet): noise band, growth, incidence, reflectance,
no echo, mixed pixels, bias, determinism, intensity and timestamps; every draw seeded."""

from __future__ import annotations

import numpy as np
import pytest

from bench.sensors.lrf_datasheet import measure_line, reported_time_s, run_bias_mm
from bench.sensors.lrf_model import LrfErrorModel

STEP_RAD = np.deg2rad(0.25)
WHITE = LrfErrorModel(reflectance=0.9)
GROUND = LrfErrorModel()
N = 761


def errors_mm(model, range_m, cos=1.0, seed=7, lines=40, bias=True):
    """Errors (mm) of `lines` lines of N steps all at range_m and incidence cos."""
    bias_mm = run_bias_mm(model, seed) if bias else 0.0
    out = []
    for key in range(lines):
        got = measure_line(model, np.full(N, range_m), np.full(N, cos), STEP_RAD, seed, key, bias_mm)
        out.append(got.range_m * 1000 - range_m * 1000)
    return np.concatenate(out)


def test_noise_at_5_m_on_white_head_on_is_inside_the_datasheet_band():
    for seed in (1, 2, 3):
        err = errors_mm(WHITE, 5.0, seed=seed)
        assert np.mean(np.abs(err) <= 30.0) >= 0.99
        assert 3.0 < err.std() < 6.0


def test_noise_grows_beyond_10_m_and_stays_in_the_50_mm_band():
    stds = [errors_mm(WHITE, r, bias=False).std() for r in (5.0, 10.0, 20.0, 29.0)]
    assert np.all(np.diff(stds) > 0) and stds[3] > 2.5 * stds[0]
    err = errors_mm(WHITE, 29.0, seed=5)
    assert np.mean(np.abs(err) <= 50.0) >= 0.95


def test_noise_grows_with_incidence_and_with_a_darker_surface():
    head_on = errors_mm(WHITE, 8.0, cos=1.0, bias=False).std()
    oblique = errors_mm(WHITE, 8.0, cos=0.25, bias=False).std()
    assert oblique / head_on == pytest.approx(np.sqrt(WHITE.sigma_mm(0.25 / 64) ** 2)
                                              / WHITE.sigma_mm(1 / 64), rel=0.05)
    assert oblique > 1.5 * head_on
    dark = errors_mm(LrfErrorModel(reflectance=0.1), 8.0, bias=False).std()
    assert dark > 2.0 * head_on


def test_no_echo_on_grazing_rays_dark_far_ground_and_beyond_the_detection_range():
    far = measure_line(GROUND, np.array([5.0, 5.0, 40.0]), np.array([1.0, 0.02, 1.0]), STEP_RAD, 1, 0, 0.0)
    assert np.isfinite(far.range_m[0]) and np.isnan(far.range_m[1]) and np.isnan(far.range_m[2])
    dark = LrfErrorModel(reflectance=0.05)
    ranges = np.array([10.0, 14.0, 20.0])
    got = measure_line(dark, ranges, np.ones(3), STEP_RAD, 1, 0, 0.0)
    assert np.isfinite(got.range_m[0]) and np.isnan(got.range_m[2])
    white = measure_line(WHITE, np.array([55.0, 65.0]), np.ones(2), STEP_RAD, 1, 0, 0.0)
    assert np.isfinite(white.range_m[0]) and np.isnan(white.range_m[1])
    assert np.all(got.intensity[np.isnan(got.range_m)] == 0)


def test_a_beam_straddling_a_depth_edge_reads_between_foreground_and_background():
    true = np.r_[np.full(50, 3.0), np.full(50, 3.5)]
    between = 0
    for key in range(200):
        got = measure_line(GROUND, true, np.ones(100), STEP_RAD, 3, key, 0.0)
        mid = got.range_m[(got.range_m > 3.05) & (got.range_m < 3.45)]
        between += len(mid)
        assert np.all(np.flatnonzero(got.mixed) >= 49) and np.all(np.flatnonzero(got.mixed) <= 50)
    assert 20 < between < 400  # some lines mix one or both edge steps, never a step away from the edge


def test_echoes_farther_apart_than_a_pulse_do_not_mix():
    true = np.r_[np.full(50, 3.0), np.full(50, 8.0)]
    for key in range(100):
        got = measure_line(GROUND, true, np.ones(100), STEP_RAD, 3, key, 0.0)
        assert not np.any((got.range_m > 3.1) & (got.range_m < 7.9))


def test_the_bias_is_one_per_run_and_differs_between_seeds():
    quiet = LrfErrorModel(noise_floor_mm=0.0, noise_mm_per_m=0.0)
    biases = [run_bias_mm(quiet, seed) for seed in range(6)]
    assert len(set(np.round(biases, 6))) == 6 and max(np.abs(biases)) <= quiet.bias_bound_mm
    for seed, bias in zip(range(3), biases, strict=False):
        err = errors_mm(quiet, 4.0, seed=seed, lines=5)
        np.testing.assert_allclose(err, bias, atol=1e-9)


def test_the_same_seed_and_line_give_the_same_scan_whatever_the_order():
    true, cos = np.linspace(1.0, 12.0, N), np.linspace(0.2, 1.0, N)
    forward = [measure_line(GROUND, true, cos, STEP_RAD, 11, k, 2.0).range_m for k in range(5)]
    backward = [measure_line(GROUND, true, cos, STEP_RAD, 11, k, 2.0).range_m for k in reversed(range(5))]
    for a, b in zip(forward, reversed(backward), strict=True):
        np.testing.assert_array_equal(a, b)
    other_seed = measure_line(GROUND, true, cos, STEP_RAD, 12, 0, 2.0).range_m
    assert not np.array_equal(forward[0], other_seed) and not np.array_equal(forward[0], forward[1])


def test_intensity_falls_with_range_incidence_and_reflectance():
    ranges = np.linspace(0.5, 25.0, 60)
    got = measure_line(WHITE, ranges, np.ones(60), STEP_RAD, 1, 0, 0.0)
    assert np.all(np.diff(got.intensity) <= 0) and got.intensity[0] > got.intensity[-1] > 0
    oblique = measure_line(WHITE, ranges, np.full(60, 0.5), STEP_RAD, 1, 0, 0.0)
    dark = measure_line(GROUND, ranges, np.ones(60), STEP_RAD, 1, 0, 0.0)
    assert np.all(oblique.intensity < got.intensity) and np.all(dark.intensity < got.intensity)
    assert got.intensity[np.argmin(np.abs(ranges - 1.0))] == pytest.approx(2940, rel=0.05)


def test_the_timestamp_is_the_step_0_time_on_the_millisecond_counter():
    times = 12.3 + 0.05 * np.arange(200) + 0.000321
    reported = np.array([reported_time_s(GROUND, t, 1, k) for k, t in enumerate(times)])
    np.testing.assert_allclose(reported * 1000, np.rint(reported * 1000), atol=1e-6)
    assert np.max(np.abs(reported - times)) <= 0.0005 + 1e-9
    jittery = LrfErrorModel(timestamp_jitter_ms=2.0, timestamp_resolution_ms=0.001)
    dt = np.array([reported_time_s(jittery, t, 1, k) for k, t in enumerate(times)]) - times
    assert 1.6 < dt.std() * 1000 < 2.4
    again = np.array([reported_time_s(jittery, t, 1, k) for k, t in enumerate(times)]) - times
    np.testing.assert_array_equal(dt, again)
