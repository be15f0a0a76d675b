"""The matchers as they ship, judged against the analytic truth of seeded synthetic lines.

The lines come from the analytic terrain and its exact ray caster (bench.terrain.analytic),
whose true rover position is known; no expectation here is a recording of the matchers' own output.
"""

import numpy as np
import pytest

from bench.terrain.analytic import AnalyticTerrain, pose_on
from estimator.slip.matchers.paper import FeatureMatchConfig
from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.reference.refmap import ReferenceMap
from scenarios.runners.synthetic_lines import Sensor, matched_lines, reference_lines, scan_line

CASES = [
    # (terrain seed, map seed, lines, range noise m, attitude error deg, prior offset m)
    (100, 0, 6, 0.002, 1.0, 0.15),
    (103, 3, 6, 0.002, 1.0, 0.0),
    (107, 7, 6, 0.005, 0.5, -0.1),
]
DENSE_MAX_MM = 10.0
"""The dense matcher's target: every line within 10 mm."""


def _lines() -> list[tuple]:
    """Seeded (line, map, prior, true y, attitude error) on a few random terrains, the prior offset."""
    out = []
    for t_seed, seed, n, noise, att, off in CASES:
        rm, lines = matched_lines(t_seed, seed, n, 0.013, noise, att, off)
        out += [(line, rm, prior, true_y, att) for line, prior, true_y in lines]
    return out


def _errors_mm(name: str, lines: list[tuple]) -> np.ndarray:
    """Position error of each line against the truth (NaN: no estimate)."""
    out = []
    for line, rm, prior, true_y, att in lines:
        cfg = None if name == "dense" else FeatureMatchConfig(n_features=10, attitude_error_deg=att)
        est = get_matcher(name, cfg).match(line, rm, prior)
        out.append(1e3 * (est.y_m - true_y) if est.valid else np.nan)
    return np.array(out)


@pytest.fixture(scope="module")
def errors() -> dict[str, np.ndarray]:
    lines = _lines()
    return {name: _errors_mm(name, lines) for name in ("M2", "M2z", "dense")}


def test_dense_finds_every_line_within_10_mm_of_the_truth(errors):
    err = errors["dense"]
    assert np.isfinite(err).all() and np.abs(err).max() <= DENSE_MAX_MM, np.round(err, 1)


def test_the_height_offset_fit_helps_m2_under_attitude_error(errors):
    median = {k: float(np.nanmedian(np.abs(v))) for k, v in errors.items()}
    assert median["dense"] < median["M2z"] < median["M2"], median


@pytest.mark.parametrize("name", ["M1", "M2", "M2z", "dense"])
def test_flat_ground_is_a_flagged_no_estimate(name):
    flat = AnalyticTerrain.flat()
    p0 = pose_on(flat, 0.0, 0.0)
    rng = np.random.default_rng(11)
    rm = ReferenceMap.from_lines(reference_lines(flat, p0, rng, Sensor(0.002)))
    line = scan_line(flat, pose_on(flat, 0.0, 0.02), np.deg2rad(50.0), rng, Sensor(0.002))
    est = get_matcher(name).match(line, rm, MatchPrior(0.01, 0.01))
    assert not est.valid and est.reason and np.isnan(est.y_m)
