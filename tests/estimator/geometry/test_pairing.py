"""Pairing scan lines with attitude and tilt at their own device time."""

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.geometry.pairing import Pairing, TimeSeries, line_window, step_times
from estimator.protocols.samples import LRF_STEP_S, AttitudeSample, ScanLine, TiltSample


def linear_pairing(n: int = 50, rate_hz: float = 50.0, **kw) -> Pairing:
    """Attitude changing linearly in time (yaw crossing +-pi), tilt sweeping at 7 deg/s."""
    p = Pairing(**kw)
    for i in range(n):
        t = i / rate_hz
        yaw = (3.0 + 0.5 * t + np.pi) % (2 * np.pi) - np.pi
        p.add_attitude(AttitudeSample(t, 0.01 + 0.02 * t, -0.05 + 0.1 * t, yaw))
        p.add_tilt(TiltSample(t, np.deg2rad(90.0 - 7.0 * t)))
    return p


def test_interpolated_attitude_exact_for_linear_motion():
    p = linear_pairing()
    for t in (0.013, 0.5, 0.777, 0.98):
        a = p.attitude_at(t)
        assert a.roll == pytest.approx(0.01 + 0.02 * t, abs=1e-12)
        assert a.pitch == pytest.approx(-0.05 + 0.1 * t, abs=1e-12)
        expected_yaw = (3.0 + 0.5 * t + np.pi) % (2 * np.pi) - np.pi
        assert np.angle(np.exp(1j * (a.yaw - expected_yaw))) == pytest.approx(0.0, abs=1e-12)


def test_yaw_wrap_interpolates_the_short_way():
    p = Pairing()
    p.add_attitude(AttitudeSample(0.0, 0.0, 0.0, np.pi - 0.02))
    p.add_attitude(AttitudeSample(0.02, 0.0, 0.0, -np.pi + 0.02))
    a = p.attitude_at(0.01)
    assert abs(abs(a.yaw) - np.pi) < 1e-12
    assert p.attitude_changed(0.0, 0.02, threshold_rad=0.05) is False
    m = p.attitude_mean(0.0, 0.02)
    assert abs(abs(m.yaw) - np.pi) < 1e-12


def test_mean_is_exact_for_linear_motion_and_averages_noise():
    p = linear_pairing()
    a = p.attitude_mean(0.105, 0.1314)
    assert a.pitch == pytest.approx(-0.05 + 0.1 * 0.5 * (0.105 + 0.1314), abs=1e-12)
    rng = np.random.default_rng(7)
    q = Pairing()
    for i in range(500):
        q.add_attitude(AttitudeSample(i / 50, 0.0, rng.normal(0.0, 0.01), 0.0))
    single = [q.attitude_at(t + 0.0132).pitch for t in np.arange(0.1, 9.0, 0.05)]
    mean = [q.attitude_mean(t, t + 0.0264).pitch for t in np.arange(0.1, 9.0, 0.05)]
    assert np.std(mean) < 0.9 * np.std(single)


def test_beyond_buffered_data_is_not_yet():
    p = linear_pairing(n=50)  # data up to 0.98 s
    assert p.attitude_at(0.98) is not None
    assert p.attitude_at(0.98 + 0.001) is None  # past the newest sample: waits for the next one
    assert p.attitude_at(0.0 - 0.001) is not None  # before the first, within the tolerance: held
    assert p.attitude_at(0.99) is None
    assert p.tilt_at(1.5) is None
    assert p.attitude_mean(0.97, 1.0) is None
    assert p.attitude_changed(0.97, 1.0, 0.01) is None
    line = ScanLine(t_s=0.97, ranges_mm=np.full(761, 2000))
    assert not p.covers(line)
    assert p.line_tilt(line) is None and p.line_attitude(line) is None
    assert p.covers(ScanLine(t_s=0.9, ranges_mm=np.full(761, 2000)))
    assert p.too_late(ScanLine(t_s=-0.5, ranges_mm=np.full(761, 2000)))


def test_per_step_tilt_follows_each_step_time():
    p = linear_pairing()
    line = ScanLine(t_s=0.4, ranges_mm=np.full(761, 2000))
    tilt = p.line_tilt(line)
    t = 0.4 + np.arange(761) * 0.05 / 1440
    np.testing.assert_allclose(tilt, np.deg2rad(90.0 - 7.0 * t), atol=1e-12)
    assert line_window(line) == pytest.approx((0.4, 0.4 + 760 * LRF_STEP_S))
    assert line_window(line)[1] - 0.4 == pytest.approx(0.02639, abs=1e-5)
    part = ScanLine(t_s=0.4, ranges_mm=np.full(10, 2000), first_step=100, cluster=3)
    np.testing.assert_allclose(step_times(part), 0.4 + (100 + 3 * np.arange(10)) * LRF_STEP_S)


def test_attitude_changed_step_in_window_and_constant():
    p = Pairing()
    for i in range(20):
        t = i * 0.02
        pitch = 0.0 if t < 0.2 else np.deg2rad(2.0)
        p.add_attitude(AttitudeSample(t, 0.0, pitch, 0.0))
    threshold = np.deg2rad(0.5)
    assert p.attitude_changed(0.17, 0.17 + 0.0264, threshold) is True  # step at 0.18 .. 0.20
    assert p.attitude_changed(0.02, 0.02 + 0.0264, threshold) is False
    assert p.attitude_changed(0.25, 0.25 + 0.0264, threshold) is False


def test_out_of_order_and_bounded():
    ts = TimeSeries(1, (False,), max_samples=5)
    for t in (0.0, 2.0, 1.0, 3.0, 4.0, 5.0, 6.0):
        ts.append(t, (t * 10,))
    assert len(ts) == 5 and ts.t_first == 2.0
    assert ts.at(2.5)[0] == pytest.approx(25.0)
    ts.append(3.0, (99.0,))
    assert ts.at(3.0)[0] == pytest.approx(99.0)
    with pytest.raises(ConfigError, match="max_samples"):
        TimeSeries(1, (False,), max_samples=1)
