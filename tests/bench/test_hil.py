"""Bench device backends over the world, and the paced HIL loop (fake wall clock)."""

from __future__ import annotations

import math
import threading
import tomllib

import numpy as np
import pytest

from bench.hil.backends import BenchAmu, BenchLrf, BenchTilt, BenchWheels
from bench.hil.onboard_config import onboard_tables, to_toml
from bench.hil.pacing import PaceConfig, PacedLoop
from bench.rover.tilt_motor import TiltMotor, TiltMotorConfig
from bench.sensors.attitude import AttitudeErrorModelConfig
from bench.world import World, WorldConfig
from estimator.onboard.config import config_from_dict
from estimator.protocols.samples import ScanLine


@pytest.fixture(autouse=True)
def no_thread_leaks():
    """Fail a test that leaves a thread behind."""
    before = set(threading.enumerate())
    yield
    left = [t.name for t in threading.enumerate() if t not in before and t.is_alive()]
    assert not left, f"threads outlived the test: {left}"


@pytest.fixture(scope="module")
def world():
    w = World(WorldConfig(speed_m_s=0.0))
    yield w
    w.close()


class FakeWall:
    """A wall clock that sleep() advances (pacing without waiting)."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


class CountingDevices:
    def __init__(self) -> None:
        self.ticks: list[float] = []

    def tick(self, now_s: float) -> None:
        self.ticks.append(now_s)


def test_backends_move_tilt_and_wheels_and_report_attitude(world):
    lock = threading.RLock()
    motor = TiltMotor(TiltMotorConfig(initial_deg=90.0))
    world.add_sensor(motor)
    tilt, wheels = BenchTilt(world, motor, lock), BenchWheels(world, lock)
    amu = BenchAmu(world, AttitudeErrorModelConfig(), lock)
    tilt.command(10.0, 50.0)  # clamped to 20 deg at 7 deg/s
    wheels.set_speed(0, 0.02)
    wheels.set_speed(1, 0.02)
    wheels.set_speed(2, 0.02)
    wheels.set_speed(3, 0.02)
    t0, c0 = world.clock.t_s, wheels.encoder_counts(0)
    world.run_until(t0 + 1.0)
    assert tilt.angle_deg() == pytest.approx(90.0 - 7.0, abs=0.05)
    assert world.drive.speed_m_s == pytest.approx(0.02)
    counts_per_m = 4096 / (2 * math.pi * 0.091)
    assert wheels.encoder_counts(0) - c0 == pytest.approx(0.02 * counts_per_m, abs=3)
    sample = amu.attitude_at(world.clock.t_s - 0.1)
    truth = world.true_attitude_at(world.clock.t_s - 0.1)
    assert (sample.roll_rad, sample.pitch_rad) == pytest.approx(truth[:2], abs=1e-9)


def test_bench_amu_adds_the_configured_bias(world):
    amu = BenchAmu(world, AttitudeErrorModelConfig(bias_pitch_deg=1.0), threading.RLock())
    t = world.clock.t_s
    assert amu.attitude_at(t).pitch_rad - world.true_attitude_at(t)[1] == pytest.approx(math.radians(1.0))


def test_paced_loop_follows_the_speed_factor(world):
    lrf, devices, wall = BenchLrf(world, threading.RLock()), CountingDevices(), FakeWall()
    loop = PacedLoop(world, lrf, devices, lrf.lock, wall, wall.sleep, PaceConfig(speed=4.0, idle_s=0.01))
    t0 = world.clock.t_s
    end = t0 + 0.5
    stats = loop.run(lambda: False, timeout_wall_s=10.0, until_sim_s=end)
    assert stats.ended_by == "sim_limit"
    assert world.clock.t_s == pytest.approx(end, abs=world.dt_s)
    assert wall.t - 100.0 == pytest.approx(0.5 / 4.0, abs=0.02)
    assert devices.ticks and devices.ticks[-1] == pytest.approx(world.clock.t_s)
    lrf.take([ScanLine(t0 + 0.2, np.zeros(761, int)), ScanLine(t0 + 0.25, np.zeros(761, int))])
    assert [s.t_s for s in lrf.scans_after(t0 + 0.2)] == [t0 + 0.25]


def test_generated_onboard_config_is_valid(tmp_path):
    tables = onboard_tables({"lrf_tcp": "socket://127.0.0.1:5000", "can_pty": "/tmp/x/can"}, tmp_path,
                            wheels=("FR", "RL", "RR"), plan={"moving_s": 4.0},
                            estimator={"odometry": "horizontal"})
    cfg = config_from_dict(tomllib.loads(to_toml(tables)))
    assert cfg.lrf.url == "socket://127.0.0.1:5000" and cfg.can.channel == "/tmp/x/can"
    assert cfg.can.wheels == ("FR", "RL", "RR") and cfg.plan.moving_s == 4.0
    assert cfg.estimator.odometry == "horizontal"


def test_a_none_value_is_left_out_of_the_generated_toml():
    """TOML has no null: an option left at None (an optional's default) is not written, so the document
    loads and the onboard reads the key's default; every other key of its table stays."""
    text = to_toml({"alarm": {"stuck": 0.9, "margin": None, "inline": {"a": 1, "b": None}}})
    assert tomllib.loads(text) == {"alarm": {"stuck": 0.9, "inline": {"a": 1}}}
