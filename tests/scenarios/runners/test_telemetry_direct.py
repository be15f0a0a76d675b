"""Direct mode's telemetry: none unless asked for (no packet to the ground tool's fixed port from a test,
a campaign or a benchmark); ``rover-bench run --mode direct`` records the in-process onboard's packets in
the run's recording, and with ``--telemetry-to HOST:PORT`` they also reach exactly that address."""

from __future__ import annotations

import json
import math
import os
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
    recorder = json.loads((tmp_path / "out" / "endpoints.json").read_text())["recorder"]
    assert endpoints == {"command": None, "telemetry": [recorder, ground.address]}
    summary = tmp_path / "gse.json"  # the recording replays in the ground tool with the rover's side
    gse = subprocess.run([script("rover-gse"), "--replay", str(tmp_path / "out" / "recording.mcap"),
                          "--summary-json", str(summary)], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "QT_QPA_PLATFORM": "offscreen"})
    assert gse.returncode == 0, gse.stdout + gse.stderr
    shown = json.loads(summary.read_text())
    received = shown["packets"]["received"]
    assert received.get("attitude", 0) >= len(times) > 0, received
    assert received.get("scan_profile", 0) >= moving, received
    assert received.get("sim_truth", 0) >= 10 * 6, received  # the simulator's truth at 10 Hz over the nod
    assert shown["packets"]["rejected_total"] == 0 and not shown["damaged"]
