"""The world: determinism, slip tracking, Experiment 1 ramp, pose history, sensors, truth."""

import numpy as np
import pytest

from bench.rover.build import RoverBuild
from bench.rover.drive import SlipProfile
from bench.world import Disturbance, World, WorldConfig
from estimator.errors import ConfigError
from estimator.protocols.samples import WheelSample

SLIP = SlipProfile(((0.0, 0.0), (3.0, 0.0), (5.0, 0.5), (8.0, 0.5), (9.0, 1.0)))


@pytest.fixture(scope="module")
def slip_run():
    with World(WorldConfig(slip=SLIP)) as w:
        w.run_until(12.0)
        yield w


@pytest.fixture(scope="module")
def ramp_run():
    with World(WorldConfig(terrain_kind="exp1_ramp", terrain_seed=1)) as w:
        w.run_until(10.0)
        yield w


def _truth_after(config, t_s):
    with World(config) as w:
        w.run_until(t_s)
        return w.terrain.z.copy(), w.truth.channel("rover"), w.drain()


def test_same_config_same_terrain_and_truth():
    cfg = WorldConfig(terrain_kind="undulating", terrain_seed=5, slip=SLIP)
    z1, t1, s1 = _truth_after(cfg, 2.0)
    z2, t2, s2 = _truth_after(cfg, 2.0)
    assert np.array_equal(z1, z2)
    assert t1.keys() == t2.keys() and all(np.array_equal(t1[k], t2[k], equal_nan=True) for k in t1)
    assert s1 == s2


def test_true_slip_follows_profile(slip_run):
    ch = slip_run.truth.channel("rover")
    t = ch["t"]
    # 1 s windows ending at t, away from the knees at 3, 5, 8, 9 s (window must lie within a segment).
    for t_end, expected in [(2.0, 0.0), (3.0, 0.0), (6.5, 0.5), (8.0, 0.5), (10.5, 1.0), (12.0, 1.0)]:
        k = int(np.argmin(np.abs(t - t_end)))
        assert ch["slip_1s"][k] == pytest.approx(expected, abs=0.02), t_end
    ramp = (t > 3.8) & (t < 5.0)  # the 1 s window inside the 3..5 s ramp: mean lags by 0.5 s
    assert np.allclose(ch["slip_1s"][ramp], SLIP.at(t[ramp] - 0.5), atol=0.02)


def test_no_slip_advances_as_commanded(slip_run):
    ch = slip_run.truth.channel("rover")
    k = int(np.argmin(np.abs(ch["t"] - 3.0)))
    assert ch["commanded_m"][k] == pytest.approx(0.06)
    assert ch["forward_m"][k] == pytest.approx(ch["commanded_m"][k], rel=0.02)
    assert ch["travel_m"][k] == pytest.approx(ch["commanded_m"][k], rel=0.02)


def test_encoders_count_commanded_rotation_despite_slip(slip_run):
    samples = [s for s in slip_run.drain() if isinstance(s, WheelSample)]
    times = np.array([s.t_s for s in samples])
    assert np.allclose(np.diff(times), 0.02)
    last = samples[-1]
    expected = 0.02 * last.t_s / 0.091 / (2 * np.pi) * 4096
    assert all(abs(c - expected) <= 1 for c in last.counts)
    ch = slip_run.truth.channel("rover")
    assert ch["travel_m"][-1] < 0.6 * ch["commanded_m"][-1]  # the body lost ground, the encoders did not


def test_exp1_pitch_rises_steadily_roll_zero(ramp_run):
    ch = ramp_run.truth.channel("rover")
    pitch, roll = np.degrees(ch["pitch"]), np.degrees(ch["roll"])
    assert pitch[0] == pytest.approx(9.5, abs=0.3)
    assert pitch[-1] == pytest.approx(11.0, abs=0.3)
    assert np.all(np.diff(pitch) > -0.02)
    assert np.abs(roll).max() < 0.3


def test_pose_history_interpolates_between_steps(ramp_run):
    w = ramp_run
    t = w.clock.t_s
    times = t - np.linspace(0.0, 0.99, 761)
    pos, rot = w.rover_pose_at(times)
    assert pos.shape == (761, 3) and rot.shape == (761, 3, 3)
    assert np.allclose(rot @ rot.transpose(0, 2, 1), np.eye(3), atol=1e-9)
    now_pos, now_rot = w.rover.world_from_rover()
    assert np.allclose(pos[0], now_pos, atol=1e-9) and np.allclose(rot[0], now_rot, atol=1e-9)
    assert pos[0][1] - pos[-1][1] == pytest.approx(0.02 * 0.99, rel=0.05)
    _, pitch, _ = w.true_attitude_at(t)
    assert np.degrees(pitch) == pytest.approx(np.degrees(w.truth.channel("rover")["pitch"][-1]), abs=0.01)
    with pytest.raises(ConfigError, match="history"):
        w.rover_pose_at(t - 5.0)


def test_plugged_sensor_called_each_step_and_outbox_ordered():
    class Probe:
        def __init__(self):
            self.calls = []

        def update(self, world, t_prev_s, t_now_s):
            self.calls.append((t_prev_s, t_now_s))
            return [WheelSample(t_s=t_now_s - 0.001, counts=(0, 0, 0, 0))]

    with World(WorldConfig()) as w:
        probe = Probe()
        w.add_sensor(probe)
        w.drain()
        w.run_until(0.5)
        assert len(probe.calls) == 1 + 120
        out = w.drain()
        assert [s.t_s for s in out] == sorted(s.t_s for s in out)
        df = w.truth.to_dataframe("rover")
        assert len(df) == 26 and {"t", "pitch", "slip_1s", "commanded_m"} <= set(df.columns)


def test_disturbance_lifts_missing_corner(tmp_path):
    dist = Disturbance(amplitude_n=80.0, period_s=2.0)
    with World(WorldConfig(build=RoverBuild.three_wheel(), disturbance=dist, speed_m_s=0.0)) as w:
        w.run_until(2.0)
        roll = np.degrees(w.truth.channel("rover")["roll"])
        path = w.truth.save_npz(tmp_path / "truth.npz")
    assert roll[0] < -3.5 and roll.max() > roll[0] + 2.0
    assert "rover/roll" in np.load(path).files
