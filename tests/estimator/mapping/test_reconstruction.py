"""Accumulating scan lines into a reconstruction, crop and export."""

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.geometry.region import Region
from estimator.mapping.reconstruction import Reconstruction


def make() -> Reconstruction:
    rec = Reconstruction()
    comp = np.array([[0.0, 1.5, 0.0], [-2.0, 2.0, 0.0], [0.5, 2.9, 0.1]])
    rec.add(comp, comp + np.array([0.0, 0.0, 0.5]), t_s=1.0)
    rec.add(np.array([[0.7, 3.5, 0.0]]), np.array([[0.7, 2.5, 0.0]]), t_s=np.array([1.05]), line=7)
    return rec


def test_accumulates_side_by_side_with_line_and_time():
    rec = make()
    arrays = rec.to_arrays()
    assert rec.n_lines == 2 and rec.n_points == 4
    assert arrays["compensated"].shape == (4, 3) == arrays["uncompensated"].shape
    np.testing.assert_array_equal(arrays["line"], [0, 0, 0, 7])
    np.testing.assert_allclose(arrays["t_s"], [1.0, 1.0, 1.0, 1.05])
    np.testing.assert_allclose(arrays["uncompensated"][:3, 2], [0.5, 0.5, 0.6])
    rec.add(np.zeros((2, 3)), np.zeros((2, 3)), t_s=2.0)
    assert rec.n_points == 6 and rec.to_arrays()["line"][-1] == 2


def test_crop_uses_each_outputs_own_points_and_the_region():
    rec = make()
    comp = rec.crop("compensated")
    np.testing.assert_allclose(comp.points, [[0.0, 1.5, 0.0], [0.5, 2.9, 0.1]])
    np.testing.assert_array_equal(comp.line, [0, 0])
    unc = rec.crop("uncompensated")
    assert len(unc) == 3 and unc.line[-1] == 7  # (0.7, 2.5) is inside when uncompensated
    narrow = rec.crop("compensated", Region(-0.1, 0.1, 1.0, 2.0))
    assert len(narrow) == 1
    with pytest.raises(ConfigError, match="compensated"):
        rec.crop("raw")


def test_empty_and_npz_export(tmp_path):
    rec = Reconstruction()
    assert rec.to_arrays()["compensated"].shape == (0, 3)
    assert len(rec.crop()) == 0
    rec = make()
    path = tmp_path / "rec.npz"
    rec.save_npz(str(path))
    with np.load(path) as data:
        np.testing.assert_array_equal(data["line"], [0, 0, 0, 7])


def test_shape_mismatch_is_refused():
    with pytest.raises(ValueError, match="differ"):
        Reconstruction().add(np.zeros((2, 3)), np.zeros((3, 3)), t_s=0.0)


@pytest.mark.parametrize("kw", [{"x_min": 1.0, "x_max": 0.0}, {"y_max": float("nan")}])
def test_region_validation(kw):
    with pytest.raises(ConfigError, match="Region"):
        Region(**kw)
