"""HIL against direct mode, side by side in one run, and the memory of a long `devices` run. Prints JSON.

- ``speed``: ramp_pitch in direct mode, then in HIL at each requested speed; the HIL run at the
  highest speed with no line lost, its real-time factor as a ratio to direct's (both factors are
  simulated seconds over the whole run's wall time: set-up, simulation, judging).
- ``latency``: from the end of a scan line in simulated time (the world stepping past it) to the
  onboard having decoded it, median and p99, at 1x and 4x (flat_standing with a 30 s moving phase).
- ``devices_memory``: RSS of `rover-bench devices --scenario ramp_pitch` over ``--minutes`` of wall time
  with an slcan client reading the AMU stream and a TCP client reading an MD stream.

Run: .venv/bin/python benchmarks/devices/bench_hil_vs_direct.py [--speeds 4 8 16 32] [--minutes 10]
[--skip ...]
The machine is shared: say how loaded it was (the JSON carries the load average before and after).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from scenarios.format.loader import load_scenario
from scenarios.runners.direct import run as run_direct
from scenarios.runners.hil import run as run_hil

sys.path.insert(0, str(Path(__file__).parent))

from bench_hil_latency import STAMPED_ONBOARD, latency_ms


def _cpu_s() -> tuple[float, float]:
    """CPU seconds used so far by this process and by its finished children (the onboard)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, kids.ru_utime + kids.ru_stime


def speed_table(speeds: list[float]) -> dict:
    """Direct and HIL real-time factors on ramp_pitch; the lossless HIL run's ratio to direct.

    Beside the wall-clock factors (which a loaded machine drags down), the CPU seconds each process
    spent per simulated second: on a machine with a free core for each, HIL's factor is bounded by
    the busier of its two processes, direct's by its one.
    """
    scn = load_scenario("ramp_pitch")
    c0 = _cpu_s()
    with tempfile.TemporaryDirectory() as tmp:
        direct = run_direct(dataclasses.replace(scn, mode="direct"), Path(tmp))["metrics"]
    direct_cpu = (_cpu_s()[0] - c0[0]) / direct["sim_s"]
    out: dict = {"scenario": scn.name, "direct_real_time_factor": direct["real_time_factor"],
                 "direct_cpu_s_per_sim_s": direct_cpu, "hil": []}
    for speed in sorted(speeds):
        c0 = _cpu_s()
        with tempfile.TemporaryDirectory() as tmp:
            m = run_hil(dataclasses.replace(scn, mode="hil"), Path(tmp), speed=speed)["metrics"]
        c1 = _cpu_s()
        lost = int(m["lines_lost"]) + int(m["onboard_lines_lost"])
        out["hil"].append({"speed": speed, "real_time_factor": m["real_time_factor"], "lines_lost": lost,
                           "max_lag_s": m["max_lag_s"], "sim_s": m["sim_s"], "wall_s": m["wall_s"],
                           "bench_cpu_s_per_sim_s": (c1[0] - c0[0]) / m["sim_s"],
                           "onboard_cpu_s_per_sim_s": (c1[1] - c0[1]) / m["sim_s"]})
    lossless = [r for r in out["hil"] if r["lines_lost"] == 0]
    best = max(lossless, key=lambda r: r["real_time_factor"], default=None)
    out["hil_best_lossless"] = best
    out["hil_over_direct"] = best["real_time_factor"] / out["direct_real_time_factor"] if best else None
    return out


def latency_table(speeds: tuple[float, ...] = (1.0, 4.0), duration_s: float = 30.0) -> list[dict]:
    """Scan-to-decode latency (median, p99) at each speed."""
    scn = dataclasses.replace(load_scenario("flat_standing", mode="hil"), duration_s=duration_s)
    rows = []
    for speed in speeds:
        with tempfile.TemporaryDirectory() as tmp:
            m = run_hil(scn, Path(tmp), speed=speed, onboard_command=STAMPED_ONBOARD)["metrics"]
            lat = latency_ms(Path(tmp) / "onboard")
        rows.append({"speed": speed, "lines": len(lat), "median_ms": float(np.median(lat)),
                     "p99_ms": float(np.percentile(lat, 99)), "max_ms": float(lat.max()),
                     "lines_lost": int(m["lines_lost"])})
    return rows


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS")


def first_gd_s(endpoints: dict, t_up: float) -> dict:
    """Seconds from the endpoints line to hokuyolx's first GD scan, and the stamps of a 5-scan MD."""
    from hokuyolx import HokuyoLX

    host, port = endpoints["lrf_tcp"].removeprefix("socket://").split(":")
    laser = HokuyoLX(addr=(host, int(port)), tsync=False, convert_time=False, timeout=3)
    try:
        laser.get_dist()
        answered = time.monotonic() - t_up
        stamps = [t for _, t, _ in laser.iter_dist(scans=5)]
    finally:
        laser.close()
    return {"first_gd_s": answered, "md_stamps_ms": stamps,
            "md_increasing": bool(np.all(np.diff(stamps) > 0))}


def _clients(endpoints: dict, stop: threading.Event, amu_counts: list) -> list[threading.Thread]:
    """An slcan client on the AMU stream and a raw TCP client on an MD stream, reading until stop."""
    import can

    def amu() -> None:
        bus = can.Bus(interface="slcan", channel=endpoints["can_pty"], bitrate=1_000_000, sleep_after_open=0)
        bus.send(can.Message(arbitration_id=0x050, data=b"\x01\x01", is_extended_id=False))
        while not stop.is_set():
            msg = bus.recv(timeout=0.2)
            if msg is not None and msg.arbitration_id == 0x041:
                amu_counts.append(time.monotonic())
        bus.shutdown()

    def lrf() -> None:
        host, port = endpoints["lrf_tcp"].removeprefix("socket://").split(":")
        with socket.create_connection((host, int(port))) as sock:
            sock.settimeout(0.5)
            sock.sendall(b"MD0000076001000\n")
            while not stop.is_set():
                with contextlib.suppress(TimeoutError):
                    sock.recv(65536)
    threads = [threading.Thread(target=f, daemon=True) for f in (amu, lrf)]
    for t in threads:
        t.start()
    return threads


def devices_memory(minutes: float) -> dict:
    """RSS of a devices run sampled every 10 s after a 10 s warm-up, with two clients attached."""
    cmd = [str(Path(sys.executable).with_name("rover-bench")), "devices", "--scenario", "ramp_pitch"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    stop, amu_times = threading.Event(), []
    try:
        endpoints = json.loads(proc.stdout.readline())
        live = first_gd_s(endpoints, time.monotonic())
        threads = _clients(endpoints, stop, amu_times)
        time.sleep(10.0)
        t0, samples = time.monotonic(), []
        while time.monotonic() - t0 < minutes * 60.0:
            samples.append((time.monotonic() - t0, _rss_mb(proc.pid)))
            time.sleep(10.0)
        samples.append((time.monotonic() - t0, _rss_mb(proc.pid)))
    finally:
        stop.set()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
    for t in threads:
        t.join(timeout=5)
    t, rss = np.array(samples).T
    slope = float(np.polyfit(t, rss, 1)[0]) if len(t) > 2 else float("nan")
    amu = np.array(amu_times)
    amu_hz = float((len(amu) - 1) / (amu[-1] - amu[0])) if len(amu) > 1 else 0.0
    return {**live, "amu_wall_hz": amu_hz, "minutes": minutes,
            "rss_start_mb": float(rss[0]), "rss_end_mb": float(rss[-1]),
            "rss_max_mb": float(rss.max()), "growth_mb": float(rss[-1] - rss[0]),
            "slope_mb_per_min": slope * 60.0}


def main() -> None:
    """Run the parts asked for and print one JSON object."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--speeds", type=float, nargs="+", default=[4.0, 8.0, 16.0, 32.0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--skip", nargs="*", default=[], choices=("speed", "latency", "memory"))
    args = parser.parse_args()
    out: dict = {"load_before": os.getloadavg()}
    if "speed" not in args.skip:
        out["speed"] = speed_table(args.speeds)
    if "latency" not in args.skip:
        out["latency"] = latency_table()
    if "memory" not in args.skip:
        out["devices_memory"] = devices_memory(args.minutes)
    out["load_after"] = os.getloadavg()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
