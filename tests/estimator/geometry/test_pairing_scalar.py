"""TimeSeries.at: the scalar path gives the array path's answer, wrap included."""

import math

import numpy as np

from estimator.geometry.pairing import TimeSeries


def test_scalar_and_array_queries_agree_across_a_yaw_wrap():
    series = TimeSeries(3, (True, False, True))
    rng = np.random.default_rng(1)
    for k in range(50):
        yaw = math.pi - 0.3 + 0.02 * k  # crosses +pi
        series.append(0.02 * k, (0.01 * k, float(rng.normal()), (yaw + math.pi) % (2 * math.pi) - math.pi))
    times = np.linspace(0.0, 0.98, 97)
    arr = series.at(times)
    for k, t in enumerate(times):
        one = series.at(float(t))
        assert np.allclose(np.cos(one - arr[k]), 1.0, atol=1e-12) and np.allclose(one[1], arr[k][1])
    assert series.at(5.0) is None and series.at(np.array([0.1, 5.0])) is None
    np.testing.assert_allclose(series.at(0.0), series.at(np.array([0.0]))[0])
