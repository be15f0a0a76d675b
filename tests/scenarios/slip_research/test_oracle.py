"""The slip oracle: a history's knots, its causal fit on travel with known errors, the sigma calibration."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.slip_research.corpus import replay
from scenarios.slip_research.histories import HISTORIES, STOPS, profile_at, synthetic_drive
from scenarios.slip_research.oracle import calibrated, calibration, knot_groups, knots, oracle_metrics

PIECEWISE = [h for h in HISTORIES if h != "slip_oscillation"]


@pytest.mark.parametrize("name", PIECEWISE)
def test_the_knots_of_a_piecewise_linear_history_are_its_table(name):
    """Sampled every 5 ms, a history's knots fall on its table's corners (within one sample)."""
    t = np.arange(0.0, HISTORIES[name][-1][0], 0.005)
    found = t[knots(t, profile_at(HISTORIES[name], t))]
    ts, ss = np.array(HISTORIES[name]).T
    rate = np.diff(ss) / np.diff(ts)
    corner = [ts[i] for i in range(1, len(ts) - 1) if abs(rate[i - 1] - rate[i]) > 1e-6]
    for tc in corner:
        assert np.min(np.abs(found - tc)) <= 0.0051, (name, tc, found)
    assert len(found) <= len(corner) + 2  # the two ends besides the corners, nothing else


def test_constant_pieces_share_one_value():
    """Steps 0 -> 0.6 -> 0.1 -> ramp -> 1: each constant piece's two knots are one parameter."""
    values = np.array([0.0, 0.0, 0.6, 0.6, 0.1, 0.1, 1.0, 1.0])
    assert knot_groups(values).tolist() == [0, 0, 1, 1, 2, 2, 3, 3]


def _metrics(name: str, sigma_m: float, seed: int = 4) -> dict:
    return oracle_metrics(synthetic_drive(HISTORIES[name], sigma_m, seed, stops=STOPS.get(name, ())))


@pytest.mark.parametrize("name", ["slip_steps", "slip_stuck_release", "slip_ramp"])
def test_with_small_white_errors_the_oracle_meets_the_criteria(name):
    """2 mm white per-line errors at 2 cm/s: slip RMSE <= 0.05 and the warning within 1 s."""
    m = _metrics(name, 0.002)
    assert m["slip_rmse"] <= 0.05
    assert m["warning_delay_s"] <= 1.0


def test_the_oracle_gets_worse_with_larger_errors():
    """Its slip RMSE and warning delay grow from 2 to 10 mm per line (it uses the information, no more)."""
    small, large = _metrics("slip_steps", 0.002), _metrics("slip_steps", 0.010)
    assert large["slip_rmse"] > small["slip_rmse"]
    assert large["warning_delay_s"] > small["warning_delay_s"]


def test_the_oracle_beats_the_filter_after_steps():
    """Knowing where the steps are is worth something: on white errors its slip RMSE is below the filter's."""
    for seed in (1, 2):
        drive = synthetic_drive(HISTORIES["slip_steps"], 0.004, seed)
        assert oracle_metrics(drive)["slip_rmse"] < replay(drive)["metrics"]["slip_rmse"]


def test_calibration_recovers_floor_and_scale():
    """Errors of std hypot(1 mm, 0.4 sigma), sigma 1.5..25 mm: floor and scale found to a few percent."""
    rng = np.random.default_rng(11)
    sigma = rng.uniform(0.0015, 0.025, 6000)
    err = rng.normal(0.0, 1.0, sigma.size) * np.hypot(0.001, 0.4 * sigma)
    floor, scale = calibration(err, sigma)
    assert floor == pytest.approx(0.001, abs=0.0004)
    assert scale == pytest.approx(0.4, abs=0.03)


def test_calibration_of_equal_sigmas_is_a_scale_alone():
    """When every line states the same sigma, only the scale can be told: floor 0, scale = true / stated."""
    rng = np.random.default_rng(12)
    floor, scale = calibration(rng.normal(0.0, 0.006, 4000), np.full(4000, 0.002))
    assert floor == 0.0
    assert scale == pytest.approx(3.0, rel=0.05)


def test_a_calibrated_drive_keeps_its_lines_and_states_the_fit():
    """calibrated() replaces the sigmas (same length, finite) and reports (floor, scale)."""
    drive = synthetic_drive(HISTORIES["slip_constant"], 0.003, 5, stated_sigma_m=0.009)
    out = calibrated(drive)
    assert out["sigma_m"].shape == drive["sigma_m"].shape and np.isfinite(out["sigma_m"]).all()
    assert out["calibration"][1] == pytest.approx(1 / 3, rel=0.1)
    assert drive["sigma_m"][0] == 0.009  # the input drive is not changed
