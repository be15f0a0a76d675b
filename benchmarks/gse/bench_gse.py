"""rover-gse under load: 80 packets of each rover kind per second (4x the scan-line rate) over real UDP
into the real window (offscreen), from a sender in another process. Reports whether the tool kept up
(every packet decoded, the lag between the newest packet sent and the newest shown), its redraw rate
and CPU use while the stream runs, and the time from the onboard sending an alarm event to the alarm
painted on the alarms panel (median, p99; target p99 < 100 ms). Prints JSON.

The window runs in a blocking Qt event loop, as ``app.exec()`` runs the tool, so the CPU figure is the
tool's own. The lag is sampled after each redraw as the newest packet sent minus the newest shown:
while the sender runs, the newest sent is taken as "now" (an upper bound, within one tick); after its
last packet, that packet's time, so the second after the stream ends, kept to show what was still
queued, does not count the silence as lag.

With ``--recording FILE`` it sends instead the packet mix of a real recording (its rates, bursts and
alarm events: ``recorded_mix.py``) at each of ``--scales`` times its rate (default 1, 5 and 10), and
reports per scale the alarm-to-screen latency, the redraws per second (target at 10x: p99 < 100 ms and
at least 4 redraws a second) and the CPU, with the machine's load.

Run: .venv/bin/python benchmarks/gse/bench_gse.py [--duration 20] [--rate 80]
     .venv/bin/python benchmarks/gse/bench_gse.py --recording OUT/recording.mcap [--scales 1,5,10]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from estimator.protocols.telemetry.examples import pkt

ROVER_KINDS = ("estimator_state", "alarm_event", "attitude", "scan_lines", "reconstruction_tile",
               "scan_profile", "device_health", "command_reply")


def tick_packets(i: int, t: float) -> dict[str, bytes]:
    """Tick i's packet of each rover kind at onboard time t (alarm events alternate raise and clear)."""
    heights = (50 * np.sin(np.arange(256) / 7.0)).astype(int).tolist()
    level = 1 if i % 2 == 0 else 0
    return {
        "estimator_state": pkt("estimator_state", t, seq=i % 16384, line_index=i, slip=0.2 + 0.1 * level,
                               alarm_level=level),
        "alarm_event": pkt("alarm_event", t, seq=i % 16384, alarm_id=i % 65535, level=level,
                           previous_level=1 - level, value=0.31 if level else 0.2,
                           threshold=0.3 if level else 0.25),
        "attitude": pkt("attitude", t, x_m=0.0, y_m=0.001 * i),
        "scan_lines": pkt("scan_lines", t, received=i, accepted=i, processed=i),
        "reconstruction_tile": pkt("reconstruction_tile", t, tile_ix=i % 8, tile_iy=(i // 8) % 8,
                                   heights_mm=heights),
        "scan_profile": pkt("scan_profile", t, n_points=96, x_mm=list(range(96)), y_mm=[1000] * 96,
                            z_mm=[0] * 96),
        "device_health": pkt("device_health", t, packets_sent=8 * i),
        "command_reply": pkt("command_reply", t, cmd_seq=i),
    }


def sender(port: int, duration_s: float, rate_hz: float, out: Path) -> None:
    """Send rate_hz packets of each rover kind per second for duration_s; onboard t = monotonic time."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent_alarms: dict[int, int] = {}
    start = time.monotonic()
    n = int(duration_s * rate_hz)
    last_t = float("nan")
    for i in range(n):
        due = start + i / rate_hz
        while (wait := due - time.monotonic()) > 0:
            time.sleep(wait)
        last_t = time.monotonic()
        packets = tick_packets(i, last_t)
        level = 1 if i % 2 == 0 else 0
        for kind in ROVER_KINDS:
            if kind == "alarm_event" and level == 1:
                sent_alarms[i % 65535] = time.monotonic_ns()
            sock.sendto(packets[kind], ("127.0.0.1", port))
    sock.close()
    out.write_text(json.dumps({"sent_per_kind": n, "alarms": sent_alarms, "last_sent_t": last_t}))


def run_gse(duration_s: float, rate_hz: float) -> dict:
    """The window on a free loopback port, fed by a sender process; the measurements."""
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from PySide6 import QtCore, QtWidgets

    from gse.link.downlink import Downlink
    from gse.ui.window import MainWindow

    _app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    downlink = Downlink("127.0.0.1:0")
    window = MainWindow(downlink=downlink, stale_after_s=5.0)
    window.resize(1400, 900)
    window.show()
    samples: list[tuple[float, float]] = []          # (when, newest onboard t shown), after each redraw
    window.timer.timeout.connect(lambda: samples.append((time.monotonic(), window.ground.store.latest_t_s())))
    out = Path(tempfile.mkdtemp()) / "sent.json"
    proc = subprocess.Popen([sys.executable, __file__, "--sender", str(downlink.address[1]), str(duration_s),
                             str(rate_hz), str(out)])
    cpu0, wall0, redraws0 = time.process_time(), time.monotonic(), window.redraws
    loop = QtCore.QEventLoop()                         # a blocking event loop, as app.exec() runs the tool
    watch = QtCore.QTimer()
    watch.timeout.connect(lambda: proc.poll() is not None and loop.quit())
    watch.start(50)
    loop.exec()
    watch.stop()
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0     # while the sender ran
    redraws = window.redraws - redraws0
    QtCore.QTimer.singleShot(1000, loop.quit)         # one more second to show what is still queued
    loop.exec()
    sent = json.loads(out.read_text())
    # the newest packet sent at a sample is at most "now" while the sender runs, its last packet after
    lags = [min(when, sent["last_sent_t"]) - shown for when, shown in samples]
    received = dict(window.ground.counters.received)
    shown = {aid: ns for aid, ns in window.alarm_shown}
    lat_ms = np.array([(shown[int(a)] - ns) / 1e6 for a, ns in sent["alarms"].items() if int(a) in shown])
    window.close()
    steady = np.asarray([x for x in lags[len(lags) // 10:] if np.isfinite(x)])
    return {
        "duration_s": duration_s, "rate_per_kind_hz": rate_hz, "kinds": len(ROVER_KINDS),
        "packets_per_s": rate_hz * len(ROVER_KINDS),
        "sent_per_kind": sent["sent_per_kind"], "received_per_kind": received,
        "lost": int(sent["sent_per_kind"] * len(ROVER_KINDS) - sum(received.values())),
        "rejected": window.ground.counters.total_rejected,
        "lag_ms": {"median": float(np.median(steady) * 1e3), "p99": float(np.percentile(steady, 99) * 1e3),
                   "max": float(steady.max() * 1e3)},
        "redraw_hz": redraws / wall, "redraw_target_hz": 1000.0 / window.redraw_ms,
        "cpu_percent_of_one_core": 100.0 * cpu / wall,
        "alarm_to_screen_ms": {"n": int(lat_ms.size), "median": float(np.median(lat_ms)),
                               "p99": float(np.percentile(lat_ms, 99)), "max": float(lat_ms.max()),
                               "target_p99": 100.0, "met": bool(np.percentile(lat_ms, 99) < 100.0)},
    }


def run_recorded(path: Path, scale: float, duration_s: float) -> dict:
    """The window on a free loopback port, fed the recording's mix at ``scale`` by a sender process."""
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from PySide6 import QtCore, QtWidgets

    from gse.link.downlink import Downlink
    from gse.models.limits import load_limits
    from gse.ui.window import MainWindow

    _app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    window = MainWindow(downlink=Downlink("127.0.0.1:0"), stale_after_s=5.0)
    window.use_limits(load_limits())                  # as rover-gse runs: the default limit set judged too
    window.resize(1400, 900)
    window.show()
    out = Path(tempfile.mkdtemp()) / "sent.json"
    proc = subprocess.Popen([sys.executable, __file__, "--mix-sender", str(window.downlink.address[1]),
                             str(path), str(scale), str(duration_s), str(out)])
    loop = QtCore.QEventLoop()                         # a blocking event loop, as app.exec() runs the tool
    started = QtCore.QTimer()                          # measure from the first datagram (the sender's set-up
    started.timeout.connect(lambda: window.ground.counters.total_received and loop.quit())   # is not load)
    started.start(5)
    loop.exec()
    started.stop()
    cpu0, wall0, redraws0 = time.process_time(), time.monotonic(), window.redraws
    load0 = os.getloadavg()[0]
    watch = QtCore.QTimer()
    watch.timeout.connect(lambda: proc.poll() is not None and loop.quit())
    watch.start(20)
    loop.exec()
    watch.stop()
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    redraws = window.redraws - redraws0
    QtCore.QTimer.singleShot(1000, loop.quit)         # one more second to show what is still queued
    loop.exec()
    sent = json.loads(out.read_text())
    shown = {aid: ns for aid, ns in window.alarm_shown}
    lat_ms = np.array([(shown[int(a)] - ns) / 1e6 for a, ns in sent["alarms"].items() if int(a) in shown])
    c = window.ground.counters
    result = {
        "scale": scale, "duration_s": wall, "packets_sent": sent["sent_total"],
        "packets_per_s": sent["sent_total"] / wall, "alarm_events_sent": len(sent["alarms"]),
        "lost": int(sent["sent_total"] - c.total_received - c.total_rejected), "rejected": c.total_rejected,
        "dropped_by_tool": c.dropped, "redraw_hz": redraws / wall,
        "cpu_percent_of_one_core": 100.0 * cpu / wall,
        "alarm_to_screen_ms": {"n": int(lat_ms.size), "not_shown": len(sent["alarms"]) - int(lat_ms.size)},
        "load_average_1min": [load0, os.getloadavg()[0]],
    }
    if lat_ms.size:
        result["alarm_to_screen_ms"].update(median=float(np.median(lat_ms)),
                                            p99=float(np.percentile(lat_ms, 99)), max=float(lat_ms.max()))
    window.close()
    return result


def recorded_cpu_cost(path: Path, scale: float, seconds: float, redraw_hz: float = 5.0) -> dict:
    """CPU time the window needs per second of the recording's mix at ``scale``, redrawn and painted
    ``redraw_hz`` times a second of it, fed in-process (no sockets, no waiting: the machine's load does not
    enter, only its speed): what the tool needs of a core to meet its targets."""
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from PySide6 import QtWidgets
    from recorded_mix import load_mix, schedule

    from gse.models.limits import load_limits
    from gse.ui.window import MainWindow

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    window = MainWindow(stale_after_s=1e6)
    window.use_limits(load_limits())
    window.timer.stop()
    window.resize(1400, 900)
    window.show()
    plan = schedule(load_mix(path), scale, seconds)
    next_redraw, redraws, redraw_cpu = 1.0 / redraw_hz, 0, 0.0
    cpu0 = time.process_time()
    for at, data, _ in plan:
        window.feed(data)
        if at >= next_redraw:
            next_redraw += 1.0 / redraw_hz
            r0 = time.process_time()
            window.redraw()
            window.timer.stop()
            app.processEvents()
            redraw_cpu += time.process_time() - r0
            redraws += 1
    cpu = time.process_time() - cpu0
    window.close()
    return {"scale": scale, "telemetry_s": seconds, "packets": len(plan),
            "cpu_fraction_of_one_core": cpu / seconds,
            "redraw_and_paint_ms": 1e3 * redraw_cpu / max(1, redraws),
            "ingest_us_per_packet": 1e6 * (cpu - redraw_cpu) / len(plan), "redraw_hz": redraw_hz}


def recorded(path: Path, scales: list[float], duration_s: float) -> dict:
    """The recording's mix and the tool at each scale of it; the 10x targets judged."""
    from recorded_mix import load_mix, rates

    out: dict = {"recording": str(path), "mix": rates(load_mix(path)), "cpus": os.cpu_count(), "runs": []}
    for scale in scales:
        out["runs"].append(run_recorded(path, scale, duration_s))
    out["cpu_cost"] = [recorded_cpu_cost(path, scale, min(duration_s, 20.0)) for scale in scales]
    top = out["runs"][-1]
    lat = top["alarm_to_screen_ms"]
    out["target_at_top_scale"] = {"scale": top["scale"], "p99_ms_under": 100.0, "redraws_per_s_at_least": 4.0,
                                  "met": bool(lat.get("p99", math.inf) < 100.0 and top["redraw_hz"] >= 4.0
                                              and lat["not_shown"] == 0)}
    return out


def cpu_cost(seconds: float, rate_hz: float, redraw_hz: float) -> dict:
    """CPU time the window needs per second of telemetry at this rate, redrawn and painted at redraw_hz
    (no sockets, no waiting: the machine's load does not enter, only its speed)."""
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from PySide6 import QtWidgets

    from gse.ui.window import MainWindow

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    window = MainWindow(stale_after_s=1e6)
    window.timer.stop()
    window.resize(1400, 900)
    window.show()
    n = int(seconds * rate_hz)
    ticks = [list(tick_packets(i, 1000.0 + i / rate_hz).values()) for i in range(n)]
    every = max(1, int(rate_hz / redraw_hz))
    redraw_cpu = 0.0
    cpu0 = time.process_time()
    for i, datagrams in enumerate(ticks):
        window.feed_many(datagrams)
        if i % every == every - 1:
            r0 = time.process_time()
            window.redraw()
            window.timer.stop()
            app.processEvents()
            redraw_cpu += time.process_time() - r0
    cpu = time.process_time() - cpu0
    window.close()
    return {"telemetry_s": seconds, "cpu_s": cpu, "cpu_fraction_of_one_core": cpu / seconds,
            "redraw_and_paint_ms": 1e3 * redraw_cpu / (n // every), "ingest_us_per_packet":
            1e6 * (cpu - redraw_cpu) / (n * len(ROVER_KINDS)), "redraw_hz": redraw_hz}


def main() -> None:
    """Parse the command line; run the sender (internal) or the benchmark."""
    if len(sys.argv) > 1 and sys.argv[1] == "--sender":
        port, duration, rate, out = sys.argv[2:6]
        sender(int(port), float(duration), float(rate), Path(out))
        return
    if len(sys.argv) > 1 and sys.argv[1] == "--mix-sender":
        from recorded_mix import load_mix, schedule, send

        port, rec, scale, duration, out = sys.argv[2:7]
        send(int(port), schedule(load_mix(rec), float(scale), float(duration)), Path(out))
        return
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--rate", type=float, default=80.0, help="packets per second of each kind")
    p.add_argument("--recording", type=Path, help="send this recording's packet mix instead")
    p.add_argument("--scales", default="1,5,10", help="with --recording: times its rate, each run in turn")
    args = p.parse_args()
    if args.recording is not None:
        scales = [float(s) for s in args.scales.split(",")]
        print(json.dumps(recorded(args.recording, scales, args.duration), indent=2))
        return
    result = run_gse(args.duration, args.rate)
    result["keeps_up"] = bool(result["lost"] == 0 and result["lag_ms"]["p99"] < 500.0)
    from gse.ui.window import REDRAW_HZ

    result["cpu_cost"] = cpu_cost(min(args.duration, 10.0), args.rate, REDRAW_HZ)
    result["cpu_cost_at_10_hz_redraw"] = cpu_cost(min(args.duration, 10.0), args.rate, 10.0)
    result["load_average_1min"] = os.getloadavg()[0]
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
