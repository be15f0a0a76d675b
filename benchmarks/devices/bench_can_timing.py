"""CAN frame timing under load: the motor statuses and the AMU cycles in device time, beside busy processes.

A HIL rig (flat_standing, the world paced at real time) runs its devices; this script is the host on
the SLCAN adapter's pty: it opens the channel at 1 Mbit/s with the adapter's timestamps on (``Z1``:
each frame line ends with the adapter's 16-bit millisecond stamp, 0..59999), starts the AMU and reads
for ``--duration`` seconds while ``--busy`` CPU-bound processes (``python -c 'while True: pass'``)
run beside it (stopped by their pid at the end). It prints JSON: per stream (the tilt status, each wheel
status, the AMU angle frame) the rate in device time from the frames' own times (the statuses' DeviceTime
signal, the adapter's stamps), the gaps between consecutive frames (min, max, share exactly 20 ms), the
rate in wall time, and the emulator's own late/lost counters.

Run: .venv/bin/python benchmarks/devices/bench_can_timing.py [--duration 20] [--busy 2] [--runs 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import serial

from estimator.protocols.motors import TiltStatus, WheelStatus, decode_motor
from estimator.protocols.slcan import CanFrame
from scenarios.format.loader import load_scenario
from scenarios.runners.hil import HilRig

PERIOD_MS = 20
STAMP_MOD_MS = 60000
"""The Lawicel timestamp wraps at 60 000 ms."""
BUSY = "while True: pass"


def parse_line(line: bytes) -> tuple[int, bytes, int] | None:
    """(identifier, data, adapter stamp in ms) of a standard frame line with a timestamp, else None."""
    if not line.startswith(b"t") or len(line) < 5:
        return None
    try:
        ident, dlc = int(line[1:4], 16), int(line[4:5])
        data = bytes.fromhex(line[5:5 + 2 * dlc].decode())
        stamp = int(line[5 + 2 * dlc:5 + 2 * dlc + 4], 16)
    except ValueError:
        return None
    return ident, data, stamp


def unwrap(stamps: list[int], modulo: int) -> np.ndarray:
    """A wrapping counter made monotonic (each step back is a wrap)."""
    arr = np.asarray(stamps, dtype=np.int64)
    steps = np.diff(arr)
    wraps = np.concatenate([[0], np.cumsum(steps < -modulo // 2)])
    return arr + wraps * modulo


def stream_figures(times_ms: np.ndarray, wall_s: float) -> dict[str, Any]:
    """Rate in device time, gaps and rate in wall time of one stream's frame times (ms)."""
    if len(times_ms) < 2:
        return {"frames": len(times_ms)}
    gaps = np.diff(times_ms)
    span_s = (times_ms[-1] - times_ms[0]) / 1000.0
    return {"frames": len(times_ms), "device_rate_hz": round((len(times_ms) - 1) / span_s, 3),
            "gap_min_ms": int(gaps.min()), "gap_max_ms": int(gaps.max()),
            "gaps_20ms_share": round(float(np.mean(gaps == PERIOD_MS)), 4),
            "wall_rate_hz": round(len(times_ms) / wall_s, 3)}


def read_wire(path: str, seconds: float) -> tuple[list[bytes], float]:
    """Every line the adapter sent in ``seconds`` after opening the channel with timestamps on."""
    port = serial.Serial(path, timeout=0.05)
    try:
        port.write(b"\r\r\rC\rS8\rZ1\rO\r")
        port.write(b"t05020101\r")  # the AMU's start: 0x050, 2 bytes, 01 01
        time.sleep(0.2)
        port.reset_input_buffer()
        buf, lines = bytearray(), []
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            buf += port.read(4096)
            *done, rest = bytes(buf).split(b"\r")
            lines += done
            buf = bytearray(rest)
        wall = time.monotonic() - t0
        port.write(b"C\r")
    finally:
        port.close()
    return lines, wall


def analyse(lines: list[bytes], wall_s: float) -> dict[str, Any]:
    """Figures per stream: statuses by their DeviceTime signal and the adapter's stamps; AMU by stamps."""
    status_ms: dict[str, list[int]] = {}
    stamp_ms: dict[str, list[int]] = {}
    for line in lines:
        parsed = parse_line(line)
        if parsed is None:
            continue
        ident, data, stamp = parsed
        if ident == 0x041:
            stamp_ms.setdefault("amu_0x041", []).append(stamp)
            continue
        try:
            message = decode_motor(CanFrame(ident, data))
        except Exception:
            continue
        if isinstance(message, TiltStatus | WheelStatus):
            name = "tilt" if isinstance(message, TiltStatus) else f"wheel_{message.wheel}"
            status_ms.setdefault(name, []).append(message.t_ms)
            stamp_ms.setdefault(name, []).append(stamp)
    out: dict[str, Any] = {}
    for name, stamps in sorted(stamp_ms.items()):
        figures = {"adapter_stamps": stream_figures(unwrap(stamps, STAMP_MOD_MS), wall_s)}
        if name in status_ms:
            figures["device_time_signal"] = stream_figures(unwrap(status_ms[name], 1 << 24), wall_s)
        out[name] = figures
    return out


def emulator_counters(rig: HilRig) -> dict[str, Any]:
    """What the emulator counted: frames lost at the adapter, frames late per device, the worst lateness."""
    devices = rig.devices
    drivers = devices.motors.drivers
    return {"adapter_frames_lost": devices.adapter.frames_lost,
            "adapter_sent_to_host": devices.adapter.sent_to_host,
            "motor_frames_late": sum(d.frames_late for d in drivers),
            "motor_max_late_ms": round(1e3 * max((d.max_late_s for d in drivers), default=0.0), 2),
            "amu_frames_late": devices.amu.frames_late,
            "amu_max_late_ms": round(1e3 * devices.amu.output.max_late_s, 2)}


def one_run(duration_s: float, busy: int) -> dict[str, Any]:
    """One rig at real time, ``busy`` CPU-bound processes beside it, the wire read for duration_s."""
    scn = dataclasses.replace(load_scenario("flat_standing", mode="hil"), duration_s=duration_s + 30.0)
    hogs: list[subprocess.Popen[bytes]] = []
    with tempfile.TemporaryDirectory() as tmp:
        rig = HilRig(scn, Path(tmp), speed=1.0, record_lines=False)
        stop = threading.Event()
        loop = threading.Thread(target=rig.loop.run, args=(stop.is_set, duration_s + 60.0), daemon=True)
        try:
            endpoints = rig.start()
            loop.start()
            hogs = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(busy)]
            lines, wall = read_wire(endpoints["can_pty"], duration_s)
        finally:
            for hog in hogs:
                hog.kill()
                hog.wait()
            stop.set()
            if loop.is_alive():
                loop.join()
            rig.close()
        counters = emulator_counters(rig)
        return {"wall_s": round(wall, 3), "max_lag_s": round(rig.loop.stats.max_lag_s, 4),
                "passes": rig.loop.stats.passes, "streams": analyse(lines, wall), "emulator": counters}


def medians(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Median over the runs of each stream's device-time rate (adapter stamps and DeviceTime signal)."""
    out: dict[str, Any] = {}
    for name in runs[0]["streams"]:
        for source in ("adapter_stamps", "device_time_signal"):
            rates = [r["streams"].get(name, {}).get(source, {}).get("device_rate_hz") for r in runs]
            rates = [x for x in rates if x is not None]
            if rates:
                out[f"{name}.{source}"] = round(statistics.median(rates), 3)
    return out


def main() -> None:
    """Run the rig ``--runs`` times; print every run's figures and the medians as JSON."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--busy", type=int, default=2)
    parser.add_argument("--runs", type=int, default=1)
    args = parser.parse_args()
    runs = [one_run(args.duration, args.busy) for _ in range(args.runs)]
    print(json.dumps({"duration_s": args.duration, "busy_processes": args.busy, "runs": runs,
                      "median_device_rate_hz": medians(runs)}, indent=1))


if __name__ == "__main__":
    main()
