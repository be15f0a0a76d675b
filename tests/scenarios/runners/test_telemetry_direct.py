"""Direct mode's telemetry: none unless asked for (no packet to the ground tool's fixed port from a test,
a campaign or a benchmark); with ``rover-bench run --mode direct --telemetry-to HOST:PORT`` the
in-process onboard's packets reach exactly that address."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest

from estimator.constants import WHEEL_NAMES
from estimator.errors import ConfigError
from estimator.protocols import telemetry as tm
from scenarios.format.loader import loads_scenario
from scenarios.runners.direct import onboard_config, simulate_run
from tests.devices import udp_listener
from tests.processes import script
from tests.scenarios.runners.test_runner_direct import NOD


def test_direct_telemetry_is_off_unless_destinations_are_named():
    scn = loads_scenario(NOD)
    off = onboard_config(scn, WHEEL_NAMES).telemetry
    assert off.enabled is False
    on = onboard_config(scn, WHEEL_NAMES, telemetry_to=["127.0.0.1:4321"]).telemetry
    assert on.enabled and on.send_to == ("127.0.0.1:4321",)
    assert on.key_file == "" and on.key_env == "", "no command port in direct mode"
    with pytest.raises(ConfigError, match="need an onboard output folder"):
        simulate_run(scn, telemetry_to=["127.0.0.1:4321"])


@pytest.mark.slow
def test_rover_bench_run_direct_sends_the_onboard_telemetry_where_told(tmp_path):
    path = tmp_path / "short_nod.toml"
    path.write_text(NOD, encoding="utf-8")
    with udp_listener() as ground:
        run = subprocess.run([script("rover-bench"), "run", str(path), "--out", str(tmp_path / "out"),
                              "--telemetry-to", ground.address], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    packets = [p for p in map(tm.decode_packet, ground.datagrams) if not p.bench_only]  # not the verdict
    kinds = {p.name for p in packets}
    assert {"attitude", "scan_lines", "device_health", "scan_profile"} <= kinds, kinds
    times = [p.t_s for p in packets if p.name == "attitude"]
    assert all(math.isfinite(t) for t in times) and np.all(np.diff(times) > 0)
    profiles = sum(p.name == "scan_profile" for p in packets)
    moving = json.loads((tmp_path / "out" / "result.json").read_text())["metrics"]["moving_lines"]
    assert profiles >= moving >= 100  # a profile for every processed line of the 6 s nod
    endpoints = json.loads((tmp_path / "out" / "onboard" / "endpoints.json").read_text())
    assert endpoints == {"command": None, "telemetry": [ground.address]}
