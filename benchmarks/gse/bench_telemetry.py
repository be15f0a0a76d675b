"""Telemetry link: packet rate by kind, and the time from the onboard raising an alarm (handing a
travel record to the downlink) to its packet arriving at a plain UDP client. JSON.

Runs ``rover-bench run slip_ramp --telemetry-to`` this client through benchmarks/stamps.py, which notes
the monotonic clock when the onboard hands each record to the downlink (OUT/onboard/telemetry_times.npz);
the client notes it on receipt (one machine: one monotonic clock).
Latencies of alarm_event packets (few per run) and of estimator_state packets (one per moving line,
same code path) are reported apart. ``python benchmarks/gse/bench_telemetry.py [--speed X]``.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from estimator.protocols import telemetry as tm


def _listen(sock: socket.socket, got: list, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            data = sock.recv(4096)
        except TimeoutError:
            continue
        got.append((time.monotonic(), data))


def _stats(ms: np.ndarray) -> dict:
    if not len(ms):
        return {"n": 0}
    return {"n": len(ms), "median_ms": round(float(np.median(ms)), 3),
            "p99_ms": round(float(np.percentile(ms, 99)), 3), "max_ms": round(float(ms.max()), 3)}


def measure(scenario: str, speed: float, out: Path) -> dict:
    """One run with the client listening; rates and latencies."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.1)
    got: list[tuple[float, bytes]] = []
    stop = threading.Event()
    thread = threading.Thread(target=_listen, args=(sock, got, stop))
    thread.start()
    bench = [sys.executable, str(Path(__file__).resolve().parents[1] / "stamps.py"), "bench"]
    try:
        subprocess.run([*bench, "run", scenario, "--speed", str(speed), "--out", str(out), "--telemetry-to",
                        f"127.0.0.1:{sock.getsockname()[1]}"], capture_output=True, timeout=1200)
    finally:
        stop.set()
        thread.join()
        sock.close()
    packets = [(t, tm.decode_packet(d)) for t, d in got]
    rover = [(t, p) for t, p in packets if not p.bench_only]
    span = rover[-1][0] - rover[0][0] if len(rover) > 1 else float("nan")
    kinds: dict[str, int] = {}
    for _, p in rover:
        kinds[p.name] = kinds.get(p.name, 0) + 1
    with np.load(out / "onboard" / "telemetry_times.npz") as times:
        cols = (times["apid"], times["t_us"], times["monotonic_s"])
        handed = {(int(a), int(t)): float(m) for a, t, m in zip(*cols, strict=True)}
    lat: dict[str, list[float]] = {"alarm_event": [], "estimator_state": []}
    for t, p in rover:
        key = (p.apid, round(p.t_s * 1e6))
        if p.name in lat and key in handed:
            lat[p.name].append((t - handed[key]) * 1e3)
    summary = json.loads((out / "onboard" / "summary.json").read_text())
    return {
        "scenario": scenario, "speed": speed, "rover_packets": len(rover), "wall_span_s": round(span, 2),
        "packets_per_s": round(len(rover) / span, 1), "per_kind_per_s": {k: round(n / span, 1)
                                                                       for k, n in sorted(kinds.items())},
        "bench_only_packets": len(packets) - len(rover),
        "sent_by_onboard": summary["telemetry"]["packets_sent"],
        "send_errors": summary["telemetry"]["send_errors"],
        "lost": summary["telemetry"]["packets_sent"] - len(rover),
        "alarm_latency": _stats(np.array(lat["alarm_event"])),
        "estimator_state_latency": _stats(np.array(lat["estimator_state"])),
        "load_1min": os.getloadavg()[0],
    }


def main() -> None:
    """Print the JSON of one measured run."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="slip_ramp")
    parser.add_argument("--speed", type=float, default=1.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print(json.dumps(measure(args.scenario, args.speed, Path(tmp) / "run"), indent=2))


if __name__ == "__main__":
    main()
