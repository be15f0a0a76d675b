"""The LRF error table and its presets: sources, the datasheet band, bad presets and parameters."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bench.sensors.lrf_model import PRESETS, LrfErrorModel, error_model, parameter_names
from estimator.errors import ConfigError

MODEL = LrfErrorModel()


def test_ideal_is_no_error_model_and_datasheet_the_table_and_the_default():
    assert PRESETS == ("ideal", "datasheet")
    assert error_model("ideal") is None
    assert error_model() == error_model("datasheet") == MODEL
    assert error_model("datasheet", {"reflectance": 0.1}).reflectance == 0.1


def test_every_figure_names_its_source():
    for f in dataclasses.fields(LrfErrorModel):
        doc = f.metadata["doc"]
        assert doc.split(":")[0].split(" ")[0] in ("datasheet", "capture", "captures", "assumed"), f.name


@pytest.mark.parametrize("range_m", [0.1, 1.0, 5.0, 10.0])
def test_white_head_on_stays_in_the_30_mm_band_to_10_m(range_m):
    assert MODEL.bias_bound_mm + 2 * MODEL.white_sigma_mm(range_m) <= 30.0


def test_white_head_on_stays_in_the_50_mm_band_to_30_m_and_grows_beyond_10_m():
    sigmas = [MODEL.white_sigma_mm(r) for r in (10.0, 15.0, 20.0, 30.0)]
    assert np.all(np.diff(sigmas) > 0)
    assert MODEL.bias_bound_mm + 2 * sigmas[-1] == pytest.approx(50.0, abs=0.1)


def test_an_unknown_preset_names_the_known_ones():
    with pytest.raises(ConfigError, match="'datsheet' is not a sensor preset; allowed: ideal, datasheet"):
        error_model("datsheet")


def test_an_unknown_parameter_names_the_known_ones():
    with pytest.raises(ConfigError, match="reflectivity: unknown key; valid keys: reference_reflectance, "
                                          "reflectance"):
        error_model("datasheet", {"reflectivity": 0.3})
    assert "timestamp_jitter_ms" in parameter_names()


def test_the_ideal_preset_takes_no_parameters():
    with pytest.raises(ConfigError, match=r"the ideal preset takes no parameters.*datasheet preset takes: "
                                          r"reference_reflectance"):
        error_model("ideal", {"reflectance": 0.3})


@pytest.mark.parametrize(("name", "value"), [("reflectance", 0.0), ("noise_floor_mm", -1.0),
                                             ("echoes", 2), ("timestamp_resolution_ms", 0.0),
                                             ("reflectance", 1.5)])
def test_a_bad_value_is_refused_naming_the_parameter(name, value):
    with pytest.raises(ConfigError, match=name):
        error_model("datasheet", {name: value})
