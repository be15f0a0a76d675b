"""Feature points F-1 and F-2 on a line with known extremes."""

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.slip.features import FEATURES, extract, f2_extremes, get_extractor


def _line():
    x = np.linspace(-2, 2, 101)
    z = np.zeros_like(x)
    z[[10, 30, 50, 70, 90]] = [0.5, 0.4, 0.3, 0.2, 0.1]
    z[[15, 35, 55, 75, 95]] = [-0.5, -0.4, -0.3, -0.2, -0.1]
    pts = np.column_stack([x, np.full_like(x, 2.0), z])
    pts[3] = np.nan
    return pts


def test_f1_one_max_one_min_per_segment():
    idx = extract("F1", _line(), 10)
    assert sorted(idx.tolist()) == [10, 15, 30, 35, 50, 55, 70, 75, 90, 95]


def test_f2_global_extremes_with_exclusion():
    pts = _line()
    pts[11, 2] = 0.49  # neighbour of the top: excluded
    assert f2_extremes(pts, 4, exclude_points=4).tolist() == [10, 15, 30, 35]
    # with 5 steps each side 15 lies next to 10 (10..15 is 5 steps)
    assert extract("F2", pts, 4).tolist() == [10, 35, 50, 75]


def test_counts_and_registry():
    assert len(extract("F1", _line(), 2)) == 2
    assert set(FEATURES) == {"F1", "F2"}
    with pytest.raises(ConfigError, match="F1"):
        get_extractor("F3")
    with pytest.raises(ConfigError):
        extract("F1", _line(), 3)


def test_too_few_points_gives_none():
    assert extract("F2", np.full((5, 3), np.nan), 2).size == 0


def test_f2_neighbourhood_counts_steps_not_valid_points():
    x = np.linspace(-2, 2, 41)
    pts = np.column_stack([x, np.full_like(x, 2.0), np.zeros_like(x)])
    pts[10, 2], pts[18, 2] = 0.5, 0.4  # 8 steps apart, but only 3 valid points apart
    pts[12:17] = np.nan
    pts[30, 2] = -0.5
    assert f2_extremes(pts, 4, exclude_points=5).tolist() == [10, 30, 18, 0]


def test_f2_rejects_a_bad_neighbourhood():
    with pytest.raises(ConfigError, match="exclude_points"):
        f2_extremes(_line(), 4, exclude_points=-1)


def test_f1_two_features_are_the_global_extremes():
    pts = _line()
    assert sorted(extract("F1", pts, 2).tolist()) == [10, 15]
