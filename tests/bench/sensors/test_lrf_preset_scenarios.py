"""Scenario files choose the LRF preset ([lrf] preset, params); bad ones are refused naming the known."""

from __future__ import annotations

from pathlib import Path

import pytest

from estimator.errors import ConfigError
from scenarios.format.loader import load_scenario
from scenarios.format.schema import LrfConfig
from scenarios.registry import library_dir
from scenarios.runners.setup_world import build_bench


def scenario(tmp_path: Path, lrf: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(f'extends = "flat_standing"\n[scenario]\nname = "s"\nduration_s = 1.0\n[lrf]\n{lrf}\n')
    return path


def test_the_default_is_the_datasheet_and_a_file_can_choose_its_parameters(tmp_path):
    assert LrfConfig().preset == "datasheet"                               # a file that says nothing
    assert load_scenario(scenario(tmp_path, "")).lrf.preset == "ideal"   # flat_standing: no sensor errors
    fault = Path(str(library_dir() / "faults" / "lrf_drop.toml"))
    names = ("ramp_pitch", "three_wheel_roll", "slip_ramp", fault)
    assert {load_scenario(n).lrf.preset for n in names} == {"datasheet"}
    scn = load_scenario(scenario(tmp_path, 'params = { reflectance = 0.1 }\npreset = "datasheet"'))
    assert scn.lrf.preset == "datasheet" and scn.lrf.params == {"reflectance": 0.1}
    bench = build_bench(scn)
    try:
        assert bench.lrf.config.error is not None and bench.lrf.config.error.reflectance == 0.1
    finally:
        bench.close()


@pytest.mark.parametrize(("lrf", "message"), [
    ('preset = "real"', "lrf.preset: 'real' is not a valid choice; allowed: 'ideal', 'datasheet'"),
    ('preset = "datasheet"\nparams = { reflectivity = 0.3 }',
     "lrf.params.reflectivity: unknown key; valid keys: reference_reflectance, reflectance"),
    ('params = { reflectance = 0.3 }', "lrf.params.reflectance: the ideal preset takes no parameters"),
    ('preset = "datasheet"\nparams = { bias_bound_mm = -1 }', "lrf.params.bias_bound_mm: -1"),
])
def test_a_preset_or_parameter_that_does_not_exist_is_refused_naming_the_known(tmp_path, lrf, message):
    with pytest.raises(ConfigError) as info:
        load_scenario(scenario(tmp_path, lrf))
    assert message in str(info.value)
