"""[slip] resweep_after_m: the onboard takes a new standing reference sweep by itself after that travel."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.errors import ConfigError
from estimator.onboard.config import config_from_dict

DEVICES = {"lrf": {"url": "loop://"}, "can": {"interface": "virtual", "channel": "x"}, "output": {"dir": "o"}}
RESWEEP_M = 0.3


def test_resweep_is_off_by_default_and_a_bad_value_names_the_allowed_range():
    assert config_from_dict(DEVICES).slip.resweep_after_m == 0.0  # never
    cfg = config_from_dict({**DEVICES, "slip": {"enabled": True, "resweep_after_m": 1.5}})
    assert cfg.slip.resweep_after_m == 1.5
    bad = [({"slip": {"enabled": True, "resweep_after_m": -0.5}},
            "slip.resweep_after_m: -0.5 is out of range; allowed 0 <= value <= 20"),
           ({"slip": {"enabled": True, "resweep_after_m": "far"}}, "slip.resweep_after_m:"),
           ({"slip": {"resweep_after_m": 1.0}},
            "slip.resweep_after_m: a value above 0 needs [slip] enabled = true"),
           ({"slip": {"enabled": True, "resweep_after_m": 1.0}, "plan": {"reference": False}},
            "slip.resweep_after_m: a value above 0 needs a plan with a reference sweep")]
    for tables, message in bad:
        with pytest.raises(ConfigError) as info:
            config_from_dict({**DEVICES, **tables}, "onboard.toml")
        assert f"onboard.toml: {message}" in str(info.value), (message, str(info.value))


@pytest.fixture(scope="module")
def resweep_run():
    """No slip at 5 cm/s for 14 s of driving (0.7 m) in direct mode, a resweep after every 0.3 m."""
    from scenarios.format.loader import parse_scenario, read_scenario
    from scenarios.runners.direct import simulate_run
    from scenarios.runners.onboard_plan import slip_tables

    data, source = read_scenario("slip_ramp")
    data["scenario"]["duration_s"] = 14.0
    data.setdefault("rover", {})["speed_m_s"] = 0.05
    data["slip"]["profile"] = []
    scn = parse_scenario(data, source, seed=0, mode="direct")
    tables = {"slip": {**slip_tables(scn)["slip"], "resweep_after_m": RESWEEP_M}}
    direct = simulate_run(scn, onboard_tables=tables)
    try:
        rover = direct.bench.world.truth.channel("rover")
    finally:
        direct.bench.close()
    return direct, rover


@pytest.mark.slow
def test_the_onboard_takes_its_own_reference_sweep_after_the_travel(resweep_run):
    direct, rover = resweep_run
    summary = direct.onboard
    assert summary["plan_done"] and summary["lines_lost"] == 0
    resweeps = summary["resweeps"]
    assert 1 <= len(resweeps) <= 3, resweeps
    first = resweeps[0]
    assert first["travel_m"] >= RESWEEP_M and first["commanded_s"] >= first["t_s"]
    t_s = np.asarray(rover["t"], float)
    fwd = np.asarray(rover["forward_m"], float)
    stand = (t_s > first["commanded_s"] + 1.0) & (t_s < first["commanded_s"] + 5.0)
    assert np.ptp(fwd[stand]) < 0.005  # the wheels stopped for the sweep
    assert 0.25 < float(np.interp(first["commanded_s"], t_s, fwd)) < 0.45
    after = [r for r in direct.records if r.t_s > first["commanded_s"] and r.travel.valid]
    assert after and min(r.travel.y_m for r in after) < 0.1  # travel counted from the new sweep
    assert fwd[-1] > 0.6  # the moving time left is driven after the stand


def test_rover_onboard_refuses_a_bad_resweep_before_it_opens_a_device(tmp_path):
    """As a user starts it: exit 2 naming the key and the allowed range, no output folder made."""
    import subprocess

    from tests.processes import script

    path = tmp_path / "onboard.toml"
    path.write_text('[lrf]\nurl = "loop://"\n[can]\ninterface = "virtual"\nchannel = "x"\n'
                    f'[output]\ndir = "{tmp_path / "out"}"\n[slip]\nenabled = true\nresweep_after_m = 25\n')
    done = subprocess.run([script("rover-onboard"), "--config", str(path)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2, done.stderr
    assert "slip.resweep_after_m: 25 is out of range; allowed 0 <= value <= 20" in done.stderr
    assert not (tmp_path / "out").exists()
