"""The datasheet preset in the LRF model over a PyBullet stand-in world (flat floor, boxes)."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from bench.draws import STREAM_LRF_IDEAL, keyed_rng
from bench.rover.tilt_motor import TiltMotor, TiltMotorConfig
from bench.sensors.lrf import LrfModel, LrfModelConfig
from bench.sensors.lrf_model import LrfErrorModel, error_model
from estimator.protocols.samples import LRF_NO_ECHO_MM, LRF_TOO_NEAR_MM
from estimator.protocols.scip import GeCommand, decode_reply
from firmware_sim.scip.data import intensities_for
from firmware_sim.scip.sensor import ScipSensor
from tests.bench.sensor_standin import StandInWorld, scripted_pose

H = 1.48


@pytest.fixture
def world():
    w = StandInWorld(scripted_pose())
    yield w
    w.close()


def datasheet_lrf(seed=3, tilt_deg=45.0, **params):
    config = LrfModelConfig(error=error_model("datasheet", params), seed=seed)
    return LrfModel(config, TiltMotor(TiltMotorConfig(initial_deg=tilt_deg)))


def ranges(world, lrf, duration_s=0.2, t0_s=0.0):
    return np.array([line.ranges_mm for line in world.run([lrf], duration_s, t0_s=t0_s)[0]])


def test_the_same_seed_gives_the_same_scans_and_another_seed_others(world):
    a, b = ranges(world, datasheet_lrf(3)), ranges(world, datasheet_lrf(3))
    c = ranges(world, datasheet_lrf(4))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_draws_follow_the_line_number_from_the_origin_not_the_start_time(world):
    early = ranges(world, datasheet_lrf(), 0.2, t0_s=0.0)
    late = ranges(world, datasheet_lrf(), 0.2, t0_s=7.3)
    assert np.array_equal(early, late)
    lrf = datasheet_lrf()
    world.run([lrf], 0.1)
    lrf.reseed()  # a HIL run: the plan begins, the lines are numbered from the next one
    assert np.array_equal(ranges(world, lrf, 0.2, t0_s=0.1), early)


def test_the_error_at_45_deg_is_the_bias_plus_the_modelled_noise(world):
    lrf = datasheet_lrf(seed=8)
    got = ranges(world, lrf, 1.0)
    recs = world.truth.records["lrf"]
    true_mm = np.array([r["range_true_m"] for r in recs]) * 1000
    sigma = np.array([r["sigma_mm"] for r in recs])
    ok = got >= 100
    err = got[ok] - true_mm[ok]
    assert abs(err.mean() - lrf.bias_mm) < 1.0
    assert np.std((err - lrf.bias_mm) / sigma[ok]) == pytest.approx(1.0, abs=0.1)
    assert np.all(sigma[ok] > LrfErrorModel().noise_floor_mm)


def test_grazing_ends_of_the_scan_have_no_echo_and_a_near_floor_is_too_near():
    w = StandInWorld(scripted_pose(start=(0.0, 0.0, -(H - 0.09))))
    try:
        (line,) = w.run([datasheet_lrf()], 0.05)[0]
        assert line.ranges_mm[380] == LRF_TOO_NEAR_MM
    finally:
        w.close()
    w = StandInWorld(scripted_pose())
    try:
        (line,) = w.run([datasheet_lrf(tilt_deg=80.0)], 0.05)[0]
        truth = w.truth.records["lrf"][0]
        hit = np.isfinite(truth["range_true_m"])
        grazing = hit & (truth["cos_incidence"] < 0.1)
        assert grazing.sum() > 20 and np.all(line.ranges_mm[grazing] == LRF_NO_ECHO_MM)
        assert np.all(line.ranges_mm[~hit] == LRF_NO_ECHO_MM)
    finally:
        w.close()


def test_a_box_edge_gives_mixed_pixels_between_box_and_floor(world):
    cid = world.client_id
    box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5, 0.3, 0.15], physicsClientId=cid)
    p.createMultiBody(0, box, basePosition=[0.0, 1.6, 0.15], physicsClientId=cid)
    lrf = datasheet_lrf(seed=2, tilt_deg=45.0)
    world.run([lrf], 1.0)
    recs = world.truth.records["lrf"]
    mixed = np.concatenate([np.flatnonzero(r["mixed"]) for r in recs])
    assert len(mixed) >= 5
    true = recs[0]["range_true_m"]
    edges = np.flatnonzero(np.abs(np.diff(true)) > 0.1)
    assert np.all(np.min(np.abs(mixed[:, None] - np.r_[edges, edges + 1][None, :]), axis=1) == 0)


def test_lines_carry_intensities_for_the_emulator_and_their_timestamp_is_on_the_ms_counter(world):
    lrf = datasheet_lrf()
    lines = world.run([lrf], 0.3, t0_s=1.23456)[0]
    for line, rec in zip(lines, world.truth.records["lrf"], strict=True):
        assert line.t_s * 1000 == pytest.approx(round(line.t_s * 1000), abs=1e-6)
        assert abs(line.t_s - rec["t_step0_s"]) <= 0.0005 + 1e-9
        inten = intensities_for(line.ranges_mm, line)
        echo = line.ranges_mm >= 100
        assert np.all(inten[echo] > 0) and np.all(inten[~echo] == 0)
        np.testing.assert_array_equal(inten, rec["intensity"])
    assert [r["t"] for r in world.truth.records["lrf"]] == [line.t_s for line in lines]


def test_the_ideal_preset_adds_the_keyed_gaussian_draw_of_each_line(world):
    lrf = LrfModel(LrfModelConfig(range_noise_mm=3.0, seed=5), TiltMotor(TiltMotorConfig(initial_deg=45.0)))
    lines = world.run([lrf], 0.2)[0]
    assert [line.t_s for line in lines] == pytest.approx(0.05 * np.arange(4), abs=1e-12)
    assert not hasattr(lines[0], "intensities") and lrf.bias_mm == 0.0
    for k in (0, 3):
        truth = world.truth.records["lrf"][k]["range_true_m"]
        noise = keyed_rng(5, STREAM_LRF_IDEAL, k).normal(0.0, 3e-3, 761)
        expected = np.rint((truth + noise) * 1000)
        hit = np.isfinite(truth) & (expected >= 100)
        np.testing.assert_array_equal(lines[k].ranges_mm[hit], expected[hit])


def test_ideal_noise_follows_the_line_number_from_the_origin_not_the_start_time(world):
    def ideal():
        tilt = TiltMotor(TiltMotorConfig(initial_deg=45.0))
        return LrfModel(LrfModelConfig(range_noise_mm=3.0, seed=5), tilt)
    early = ranges(world, ideal(), 0.2, t0_s=0.0)
    lrf = ideal()
    world.run([lrf], 0.1)
    assert lrf.reseed() == pytest.approx(0.1)  # the next line not yet cast
    assert np.array_equal(ranges(world, lrf, 0.2, t0_s=0.1), early)


class _OneLine:
    """An LRF backend holding one line (the SCIP emulator's view of the model)."""

    def __init__(self, line):
        self.line = line

    def now_s(self):
        return self.line.t_s + 0.06

    def latest_scan(self):
        return self.line

    def scans_after(self, t_s):
        return [self.line] if self.line.t_s > t_s else []


def test_the_emulator_answers_ge_with_the_models_intensities_and_timestamp(world):
    (line,) = world.run([datasheet_lrf()], 0.05, t0_s=2.0004)[0]
    sensor = ScipSensor(_OneLine(line))
    reply = decode_reply(sensor.scan_bytes(GeCommand(), line).rstrip(b"\n"))
    np.testing.assert_array_equal(reply.ranges, line.ranges_mm)
    np.testing.assert_array_equal(reply.intensities, line.intensities)
    assert reply.timestamp_ms == round(line.t_s * 1000) == 2000
