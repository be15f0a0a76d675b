"""The whole geometry pipeline on analytically synthesised samples."""

import math

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.mapping.odometry import OdometryConfig
from estimator.mapping.pipeline import Pipeline, PipelineConfig
from estimator.protocols.samples import LRF_STEP_S, AttitudeSample, ScanLine, TiltSample, WheelSample
from tests.estimator.geometry.synthetic import floor_ranges_m

MPC = 2 * math.pi * 0.091 / 4096  # metres per encoder count


def tilt_at(t):
    """Tilt sweeping down from 60 deg at 7 deg/s."""
    return np.deg2rad(60.0 - 7.0 * np.asarray(t))


def synthesise(n_lines=40, roll=0.0, pitch=0.0, yaw=0.0, floor_roll=None, floor_pitch=None,
               speed=0.0, attitude=None):
    """Samples of a rover over a plane: (attitudes, tilts, wheels, lines); the floor's own attitude
    in the rover frame (floor_roll, floor_pitch) defaults to the rover's attitude (level floor)."""
    fr = roll if floor_roll is None else floor_roll
    fp = pitch if floor_pitch is None else floor_pitch
    duration = 0.01 + n_lines * 0.05 + 0.1
    att_fn = attitude or (lambda t: (roll, pitch, yaw))
    atts = [AttitudeSample(t, *att_fn(t)) for t in np.arange(0.0, duration, 0.02)]
    tilts = [TiltSample(t, float(tilt_at(t))) for t in np.arange(0.0, duration, 0.01)]
    wheels = [WheelSample(t, (round(speed * t / MPC),) * 4) for t in np.arange(0.0, duration, 0.05)]
    lines = []
    for i in range(n_lines):
        t = 0.01 + 0.05 * i
        tilt = tilt_at(t + np.arange(761) * LRF_STEP_S)
        r = floor_ranges_m(tilt, fr, fp)
        lines.append(ScanLine(t, np.where(np.isfinite(r) & (r < 30.0), r * 1e3, 1.0)))
    return atts, tilts, wheels, lines


def in_time_order(*streams):
    """All samples merged by device time (lines after the samples of the same time)."""
    merged = [s for stream in streams for s in stream]
    return sorted(merged, key=lambda s: s.t_s)


def run(samples, config=None):
    pipe = Pipeline(config)
    for s in samples:
        pipe.add(s)
    pipe.flush()
    return pipe, pipe.drain_results()


@pytest.mark.parametrize("average", [False, True])
@pytest.mark.parametrize(("roll_deg", "pitch_deg"), [(0.0, 8.0), (5.0, 0.0), (-4.0, 6.0)])
def test_tilted_standing_rover_reconstructs_a_flat_floor(roll_deg, pitch_deg, average):
    roll, pitch = math.radians(roll_deg), math.radians(pitch_deg)
    config = PipelineConfig(average_attitude=average)
    pipe, results = run(in_time_order(*synthesise(roll=roll, pitch=pitch, yaw=1.0)), config)
    assert len(results) == 40
    comp = pipe.reconstruction.points("compensated").points
    unc = pipe.reconstruction.points("uncompensated").points
    assert len(comp) > 40 * 300
    np.testing.assert_allclose(comp[:, 2], 0.0, atol=1e-9)
    assert np.abs(unc[:, 2]).max() > 0.05
    r = results[0]
    assert r.attitude.pitch == pytest.approx(pitch) and r.attitude.yaw == pytest.approx(1.0)
    assert r.tilt_rad == pytest.approx(float(tilt_at(0.01 + 380 * LRF_STEP_S)), abs=1e-9)
    assert not any(x.attitude_changed or x.pose_held for x in results)


def test_rover_climbing_a_slope_places_lines_on_the_slope():
    slope = math.radians(6.0)
    atts, tilts, wheels, lines = synthesise(pitch=slope, yaw=0.3, floor_roll=0.0, floor_pitch=0.0, speed=0.02)
    pipe, results = run(in_time_order(atts, tilts, wheels, lines))
    pts = pipe.reconstruction.points("compensated").points
    np.testing.assert_allclose(pts[:, 2] - pts[:, 1] * math.tan(slope), 0.0, atol=1e-9)
    last = results[-1]
    t_mid = last.t_s + 380 * LRF_STEP_S
    assert last.pose.travel_m == pytest.approx(0.02 * t_mid, abs=2e-4)
    assert last.pose.position[1] == pytest.approx(0.02 * t_mid * math.cos(slope), abs=2e-4)
    flat = Pipeline(PipelineConfig(odometry=OdometryConfig(mode="horizontal")))
    for s in in_time_order(atts, tilts, wheels, lines):
        flat.add(s)
    p2 = flat.reconstruction.points("compensated").points
    assert np.abs(p2[:, 2] - p2[:, 1] * math.tan(slope)).max() > 1e-3  # ignores the climb


def test_any_interleaving_gives_the_same_results_in_time_order():
    atts, tilts, wheels, lines = synthesise(n_lines=20, roll=0.03, pitch=0.1, speed=0.02)
    _, ordered = run(in_time_order(atts, tilts, wheels, lines))
    rng = np.random.default_rng(5)
    shuffled_lines = [lines[i] for i in rng.permutation(len(lines))]
    _, late = run(shuffled_lines + wheels + atts + tilts)
    assert [r.t_s for r in late] == [r.t_s for r in ordered] == sorted(r.t_s for r in ordered)
    for a, b in zip(ordered, late, strict=True):
        np.testing.assert_allclose(a.points_compensated, b.points_compensated, atol=1e-12)


def test_lines_wait_for_attitude_and_tilt():
    atts, tilts, _, lines = synthesise(n_lines=5)
    pipe = Pipeline(PipelineConfig(use_wheels=False))
    for line in lines:
        pipe.add(line)
    for t in tilts:
        pipe.add(t)
    assert pipe.drain_results() == [] and pipe.pending_lines == 5
    for a in atts[:5]:  # attitude up to 0.08 s: covers line 0 (0.01..0.036), not line 1 (0.06..0.086)
        pipe.add(a)
    assert [r.index for r in pipe.drain_results()] == [0]
    for a in atts[5:]:
        pipe.add(a)
    assert len(pipe.drain_results()) == 4 and pipe.pending_lines == 0


def test_missing_wheel_data_holds_the_pose_after_the_wait():
    atts, tilts, wheels, lines = synthesise(n_lines=20, speed=0.02)
    pipe = Pipeline()
    for s in in_time_order(atts, tilts, wheels[:3], lines):  # wheels stop after 0.1 s
        pipe.add(s)
    results = pipe.drain_results()
    assert results and not results[0].pose_held and results[-1].pose_held
    assert pipe.pending_lines > 0  # the latest lines still wait for wheel data (or the wait)
    pipe.flush()
    assert pipe.pending_lines == 0


def test_attitude_step_flags_only_the_lines_that_span_it():
    step_t = 0.5
    atts, tilts, wheels, lines = synthesise(
        n_lines=20, attitude=lambda t: (0.0, 0.0 if t < step_t else math.radians(2.0), 0.0)
    )
    _, results = run(in_time_order(atts, tilts, wheels, lines))
    flagged = [r.t_s for r in results if r.attitude_changed]
    # attitude samples at 0.48 (0 deg) and 0.50 (2 deg): the ramp between them is seen by windows
    # that overlap (0.48, 0.50): only the line starting at 0.46 (window 0.46..0.486)
    assert flagged == [pytest.approx(0.46)]


@pytest.mark.parametrize(("field", "value"), [("wheel_wait_s", -1.0), ("use_wheels", "yes"),
                                              ("max_pending_lines", 0), ("region", (0, 1, 0, 1))])
def test_config_validation(field, value):
    with pytest.raises(ConfigError, match=field):
        PipelineConfig(**{field: value})


def test_unknown_sample_type_lists_the_valid_ones():
    with pytest.raises(TypeError, match="ScanLine"):
        Pipeline().add(object())
