"""rover-onboard against the emulated devices as a user runs it, and the devices failing under it:

- ``rover-bench devices --lrf-port N --pty-dir DIR`` killed by its pid mid-run and started again on the
  same endpoints (a power cycle of the devices): their clocks restart from zero, and the onboard, which
  reconnects to them, must end with exit 3 naming the reboot, never exit 0 over mixed clocks;
- the devices killed and not started again (a power cut): exit 3 naming the port loss first, with its
  time, then the silence watch that fired after it;
- the AMU falling silent on CAN (the emulator's fault injector, CanFaults.silent_after_s) while the
  motor drivers still report: exit 3 naming the AMU within the bus's silence limit.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

from bench.hil.onboard_config import onboard_tables, to_toml
from estimator.onboard.exits import EXIT_DEVICE
from estimator.onboard.results import load_summary
from tests import processes

pytestmark = pytest.mark.paced

ONBOARD = processes.script("rover-onboard")
KILL_AFTER_S = 8.0
"""Wall seconds of the onboard's run before the devices are killed (ramp_pitch's plan lasts longer)."""
AMU_SILENT_AFTER_S = 8.0
"""Device (simulated) time at which the AMU stops sending; the onboard starts a few seconds after 0."""
SILENCE_S = 3.0
"""The onboard config's [can] silence_s in the AMU test (the limit that AMU silence is held to)."""


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _write_config(path: Path, endpoints: dict, out: Path, silence_s: float) -> Path:
    tables = onboard_tables(endpoints, out, wheels=tuple(endpoints["wheels"]), plan=endpoints["plan"],
                            estimator={}, lrf="lrf_tcp")
    tables["can"]["silence_s"] = silence_s
    path.write_text(to_toml(tables), encoding="utf-8")
    return path


def test_devices_power_cycled_mid_run_end_the_onboard_with_exit_3_naming_the_reboot(tmp_path):
    port, pty_dir = _free_port(), tmp_path / "dev"
    pty_dir.mkdir()
    args = ("--scenario", "ramp_pitch", "--lrf-port", str(port), "--pty-dir", str(pty_dir))
    out, err_path = tmp_path / "out", tmp_path / "onboard.err"
    with contextlib.ExitStack() as stack:
        first, endpoints = stack.enter_context(processes.devices(*args))
        # the config names the pinned endpoints (DIR/can, the fixed TCP port), as udev names would;
        # a long silence limit, so that the devices' restart is seen as what it is, not as silence
        config = _write_config(tmp_path / "onboard.toml", {**endpoints, "can_pty": str(pty_dir / "can")},
                               out, silence_s=60.0)
        err = stack.enter_context(err_path.open("w", encoding="utf-8"))
        onboard = stack.enter_context(processes.child([ONBOARD, "--config", str(config)], stderr=err))
        time.sleep(KILL_AFTER_S)
        assert onboard.poll() is None, err_path.read_text(encoding="utf-8")
        os.kill(first.pid, signal.SIGKILL)  # the power cut: no goodbye on any port
        first.wait(timeout=10)
        _, again = stack.enter_context(processes.devices(*args))
        assert again["lrf_tcp"] == endpoints["lrf_tcp"]
        t_back = time.monotonic()
        code = onboard.wait(timeout=90)
        noticed_s = time.monotonic() - t_back
    text = err_path.read_text(encoding="utf-8")
    assert code == EXIT_DEVICE, text
    summary = load_summary(out)
    failure = summary["device_failure"]
    assert summary["stopped_by"] == "device" and not summary["plan_done"]
    assert " rebooted: its clock restarted at onboard t=" in failure, failure
    assert "rebooted" in text and "Traceback" not in text
    assert all(t1 >= t0 for t0, t1 in summary["phases"].values()), summary["phases"]
    kinds = [f["kind"] for f in summary["faults"]]
    assert "port_lost" in kinds and kinds[-1] == "rebooted", summary["faults"]
    assert summary["lines_out_of_order"] == 0
    print(f"reboot noticed {noticed_s:.2f} s after the devices were back: {failure}; {summary['faults']}")


def test_a_power_cut_names_the_port_loss_first_not_the_watchdog_that_fired_after_it(tmp_path):
    out, err_path = tmp_path / "out", tmp_path / "onboard.err"
    with contextlib.ExitStack() as stack:
        devices, endpoints = stack.enter_context(processes.devices("--scenario", "ramp_pitch"))
        config = _write_config(tmp_path / "onboard.toml", endpoints, out, silence_s=SILENCE_S)
        err = stack.enter_context(err_path.open("w", encoding="utf-8"))
        onboard = stack.enter_context(processes.child([ONBOARD, "--config", str(config)], stderr=err))
        time.sleep(KILL_AFTER_S)
        assert onboard.poll() is None, err_path.read_text(encoding="utf-8")
        os.kill(devices.pid, signal.SIGKILL)  # the power cut; the devices do not come back
        t_cut = time.monotonic()
        code = onboard.wait(timeout=60)
        ended_s = time.monotonic() - t_cut
    assert code == EXIT_DEVICE, err_path.read_text(encoding="utf-8")
    failure = load_summary(out)["device_failure"]
    losses, then, watch = failure.partition("; then ")
    assert then, failure  # the port losses first, then the watch that fired after them
    assert re.fullmatch(r"(?:(?:can|lrf): port lost at onboard t=[\d.]+ s \(no data since\)(?:; )?)+",
                        losses), failure
    assert "can: port lost" in losses, failure  # both devices were cut: the bus at least is named
    # the bus's watches share one limit: the motor statuses or the AMU frames fire first, by a few ms
    fired = r"(?:can: .*no motor status frames|amu: .*no attitude frames).*: silent for"
    assert re.match(fired, watch), failure
    print(f"power cut: onboard ended {ended_s:.2f} s after the cut: {failure}")


def test_a_silent_amu_on_can_ends_the_onboard_with_exit_3_naming_it_within_the_limit(tmp_path):
    from firmware_sim.faults import CanFaults, CanFaultState
    from scenarios.format.loader import load_scenario
    from scenarios.runners.hil import HilRig
    from scenarios.runners.onboard_plan import plan_table

    scn = load_scenario("ramp_pitch")
    rig = HilRig(scn, tmp_path / "run", 1.0, record_lines=False, truth_records=100)
    rig.devices.amu.output.faults = CanFaultState(CanFaults(silent_after_s=AMU_SILENT_AFTER_S))
    stop = threading.Event()
    pacer = None
    try:
        endpoints = {**rig.start(), "wheels": list(rig.wheels()), "plan": plan_table(scn)}
        pacer = threading.Thread(target=rig.loop.run, args=(stop.is_set,), kwargs={"timeout_wall_s": 300.0},
                                 daemon=True)
        pacer.start()
        config = _write_config(tmp_path / "onboard.toml", endpoints, tmp_path / "out", silence_s=SILENCE_S)
        done = subprocess.run([ONBOARD, "--config", str(config)], capture_output=True, text=True, timeout=120)
        world_s = rig.bench.world.clock.t_s
    finally:
        stop.set()
        if pacer is not None:
            pacer.join(timeout=10)
        rig.close()
    assert done.returncode == EXIT_DEVICE, done.stderr
    summary = load_summary(tmp_path / "out")
    failure = summary["device_failure"]
    assert failure.startswith("amu: slcan:") and "no attitude frames (0x041..0x043): silent for" in failure
    assert summary["can_stats"]["attitude_samples"] > 0, "the AMU was heard before it fell silent"
    assert summary["can_stats"]["tilt_samples"] > 0, "the motors reported"
    # the onboard ended within the limit (plus a loaded machine's lag) after the AMU's last frame
    assert world_s - AMU_SILENT_AFTER_S < SILENCE_S + 3.0, (world_s, failure)
    print(f"silent AMU: onboard ended {world_s - AMU_SILENT_AFTER_S:.2f} s of device time after the AMU "
          f"stopped (limit {SILENCE_S} s): {failure}")
