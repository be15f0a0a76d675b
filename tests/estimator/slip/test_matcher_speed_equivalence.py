"""The speed work on M-1, M-2 and dense changed no answer: estimates recorded from the code before it.

EXPECTED was written by running the matchers as they were before the optimisation (commit 020ef4b)
on the seeded synthetic lines built here, rounded to 0.1 mm; the fast code must reproduce them within
one search step (M-1, M-2: the step is 2 mm, in practice they agree to the rounding) and 0.2 mm
(dense), with the same validity and reason. The maps are built as they were then (no occlusion mask,
no grid smoothing: MAP_AS_RECORDED) and dense smooths 5 points as it did; those later changes are
measured by the fig15 reproduction and the benchmarks.
"""

import math

import numpy as np
import pytest

from estimator.slip.matchers.dense import DenseConfig
from estimator.slip.matchers.paper import FeatureMatchConfig
from estimator.slip.matching import MatchPrior, get_matcher
from estimator.slip.refmap import ReferenceMap, RefMapConfig
from scenarios.reproduce.synthetic_terrain import (
    AnalyticTerrain,
    Sensor,
    pose_on,
    reference_lines,
    scan_line,
    truth_offset,
)

METHODS = {
    "F1M1": ("M1", FeatureMatchConfig(n_features=10)),
    "F1M2": ("M2", FeatureMatchConfig(n_features=10)),
    "F2M2": ("M2", FeatureMatchConfig(n_features=10, features="F2")),
    "dense": ("dense", DenseConfig(smooth_points=5)),
}
TOL_M = {"F1M1": 0.002, "F1M2": 0.002, "F2M2": 0.002, "dense": 0.0002}
"""M-1/M-2: one search step; dense: 0.2 mm."""
ROUND_TOL_M = 0.00005 + 1e-9
"""Half the 0.1 mm rounding of the literals."""
MAP_AS_RECORDED = RefMapConfig(occlusion_gap_ratio=0, grid_smooth_m=(0.0, 0.0))
CASES = [
    # (terrain seed, map seed, lines, range noise m, attitude error deg, prior offset m)
    (100, 0, 6, 0.002, 1.0, 0.15),
    (103, 3, 6, 0.002, 1.0, 0.0),
    (107, 7, 6, 0.005, 0.5, -0.1),
]


def _lines():
    """Seeded (case id, line, map, prior) over a few random terrains and one flat (degenerate) one."""
    out = []
    for t_seed, seed, n, noise, att, off in CASES:
        ter = AnalyticTerrain.random(t_seed)
        p0 = pose_on(ter, 0.0, 0.0)
        rng = np.random.default_rng(seed)
        rm = ReferenceMap.from_lines(reference_lines(ter, p0, rng, Sensor(noise)), MAP_AS_RECORDED)
        for i in range(n):
            pose = pose_on(ter, 0.0, 0.013 * i)
            line = scan_line(ter, pose, np.deg2rad(rng.uniform(40, 60)), rng, Sensor(noise, att))
            tru = truth_offset(pose, p0)
            out.append((f"{t_seed}-{i}", line, rm, MatchPrior(tru[1] - 0.01 + off, 0.01, 0.0, tru[2])))
    flat = AnalyticTerrain.flat()
    p0 = pose_on(flat, 0.0, 0.0)
    rng = np.random.default_rng(11)
    rm = ReferenceMap.from_lines(reference_lines(flat, p0, rng, Sensor(0.002)), MAP_AS_RECORDED)
    line = scan_line(flat, pose_on(flat, 0.0, 0.02), np.deg2rad(50.0), rng, Sensor(0.002))
    out.append(("flat-0", line, rm, MatchPrior(0.01, 0.01)))
    return out


def estimates() -> dict[str, list[tuple]]:
    """Per method, (case id, y_m, sigma_m, valid, reason) rounded to 0.1 mm, for every line."""
    lines = _lines()
    out = {}
    for key, (name, cfg) in METHODS.items():
        m = get_matcher(name, cfg)
        rows = []
        for cid, line, rm, prior in lines:
            e = m.match(line, rm, prior)
            y = round(e.y_m, 4) if e.valid else math.nan
            s = round(e.sigma_m, 4) if e.valid else math.nan
            rows.append((cid, y, s, e.valid, e.reason))
        out[key] = rows
    return out


NO_MEET = "no feature meets the crossing profile inside the search range"
FLAT = "flat profiles: no feature's reference height changes by 3 mm"
LOW_CONTRAST = "degenerate terrain: too little relief along Y (cost contrast 0.12)"

EXPECTED: dict[str, list[tuple]] = {
    'F1M1': [
        ('100-0', 0.0789, 0.0741, True, ''),
        ('100-1', math.nan, math.nan, False, NO_MEET),
        ('100-2', 0.0947, 0.0599, True, ''),
        ('100-3', 0.2359, 0.0052, True, ''),
        ('100-4', math.nan, math.nan, False, NO_MEET),
        ('100-5', 0.3668, 0.0923, True, ''),
        ('103-0', -0.0127, 0.0146, True, ''),
        ('103-1', 0.0499, 0.0383, True, ''),
        ('103-2', 0.0067, 0.0247, True, ''),
        ('103-3', -0.0022, 0.0039, True, ''),
        ('103-4', 0.049, 0.0155, True, ''),
        ('103-5', 0.0012, 0.001, True, ''),
        ('107-0', -0.1023, 0.069, True, ''),
        ('107-1', -0.1279, 0.0179, True, ''),
        ('107-2', -0.1758, 0.0815, True, ''),
        ('107-3', 0.0175, 0.0853, True, ''),
        ('107-4', -0.0047, 0.109, True, ''),
        ('107-5', -0.0493, 0.0454, True, ''),
        ('flat-0', math.nan, math.nan, False, NO_MEET),
    ],
    'F1M2': [
        ('100-0', 0.0167, 0.0107, True, ''),
        ('100-1', 0.0576, 0.0141, True, ''),
        ('100-2', 0.0672, 0.0181, True, ''),
        ('100-3', 0.0548, 0.0069, True, ''),
        ('100-4', 0.0962, 0.0129, True, ''),
        ('100-5', 0.1057, 0.0056, True, ''),
        ('103-0', 0.0088, 0.0059, True, ''),
        ('103-1', 0.0128, 0.0012, True, ''),
        ('103-2', 0.0218, 0.0022, True, ''),
        ('103-3', 0.0375, 0.0016, True, ''),
        ('103-4', 0.0547, 0.0026, True, ''),
        ('103-5', 0.0646, 0.0026, True, ''),
        ('107-0', 0.0152, 0.0037, True, ''),
        ('107-1', 0.0091, 0.0039, True, ''),
        ('107-2', 0.0348, 0.0011, True, ''),
        ('107-3', 0.0435, 0.0014, True, ''),
        ('107-4', 0.0286, 0.0066, True, ''),
        ('107-5', 0.0534, 0.0019, True, ''),
        ('flat-0', math.nan, math.nan, False, FLAT),
    ],
    'F2M2': [
        ('100-0', 0.0167, 0.0111, True, ''),
        ('100-1', 0.0576, 0.0154, True, ''),
        ('100-2', math.nan, math.nan, False, FLAT),
        ('100-3', 0.0548, 0.0029, True, ''),
        ('100-4', 0.0962, 0.014, True, ''),
        ('100-5', 0.11, 0.0048, True, ''),
        ('103-0', -0.0279, 0.0041, True, ''),
        ('103-1', 0.0125, 0.001, True, ''),
        ('103-2', 0.0555, 0.0031, True, ''),
        ('103-3', 0.0427, 0.001, True, ''),
        ('103-4', -0.0147, 0.0028, True, ''),
        ('103-5', 0.1082, 0.0074, True, ''),
        ('107-0', 0.0251, 0.0041, True, ''),
        ('107-1', -0.1263, 0.004, True, ''),
        ('107-2', 0.0363, 0.0013, True, ''),
        ('107-3', 0.0426, 0.001, True, ''),
        ('107-4', 0.0276, 0.0014, True, ''),
        ('107-5', 0.0572, 0.0024, True, ''),
        ('flat-0', math.nan, math.nan, False, FLAT),
    ],
    'dense': [
        ('100-0', -0.0012, 0.006, True, ''),
        ('100-1', 0.013, 0.0038, True, ''),
        ('100-2', 0.0274, 0.004, True, ''),
        ('100-3', 0.0404, 0.0069, True, ''),
        ('100-4', 0.0532, 0.004, True, ''),
        ('100-5', 0.0667, 0.0098, True, ''),
        ('103-0', 0.0002, 0.0031, True, ''),
        ('103-1', 0.0129, 0.0045, True, ''),
        ('103-2', 0.0269, 0.0046, True, ''),
        ('103-3', 0.0385, 0.0029, True, ''),
        ('103-4', 0.0516, 0.003, True, ''),
        ('103-5', 0.0649, 0.0039, True, ''),
        ('107-0', 0.0008, 0.0038, True, ''),
        ('107-1', 0.0046, 0.0068, True, ''),
        ('107-2', 0.0267, 0.0041, True, ''),
        ('107-3', 0.0419, 0.0039, True, ''),
        ('107-4', 0.0547, 0.0046, True, ''),
        ('107-5', 0.0678, 0.0045, True, ''),
        ('flat-0', math.nan, math.nan, False, LOW_CONTRAST),
    ],
}
"""Filled from the pre-optimisation code (see the module docstring)."""


@pytest.fixture(scope="module")
def got():
    return estimates()


@pytest.mark.parametrize("key", list(METHODS))
def test_same_answers_as_before_the_speed_work(got, key):
    exp = EXPECTED[key]
    assert [r[0] for r in got[key]] == [r[0] for r in exp]
    for (cid, y, s, valid, reason), (_, y0, s0, valid0, reason0) in zip(got[key], exp, strict=True):
        assert (valid, reason) == (valid0, reason0), cid
        if valid:
            assert abs(y - y0) <= TOL_M[key] + ROUND_TOL_M, (cid, y, y0)
            assert abs(s - s0) <= TOL_M[key] + ROUND_TOL_M, (cid, s, s0)


@pytest.mark.parametrize("key", ["F1M1", "F1M2", "F2M2"])
def test_paper_matchers_agree_to_the_rounding(got, key):
    """Stronger than the allowed step: the vectorised M-1/M-2 give the same numbers (0.1 mm rounding)."""
    for (cid, y, s, valid, _), (_, y0, s0, _, _) in zip(got[key], EXPECTED[key], strict=True):
        if valid:
            assert abs(y - y0) <= 2 * ROUND_TOL_M and abs(s - s0) <= 2 * ROUND_TOL_M, (cid, y, y0, s, s0)


def test_cases_cover_valid_and_invalid_answers():
    """The recorded set is not trivial: every method has valid answers, and some line is refused."""
    for rows in EXPECTED.values():
        assert sum(r[3] for r in rows) >= len(rows) // 2
    assert any(not r[3] for rows in EXPECTED.values() for r in rows)
