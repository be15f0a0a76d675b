"""The packet mix of a real recording, for bench_gse.py: what a run sent the ground tool, when, and at k times
its rate.

Every packet of a recording's ``/telemetry``, ``/truth`` and ``/bench`` channels (what a live tool receives)
at its capture time. To fill a benchmark's duration the run is played again after itself, each pass with
onboard times moved on past the last one (so the tool sees one long session, never a restart) and its alarm
ids moved on too (each alarm event is told apart when it reaches the screen); packets are encoded again
with the interface's encoder, untagged. At scale k the capture times are divided by k: k times the
packets and k times the alarm events per second, in the recording's bursts.
"""

from __future__ import annotations

import json
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from estimator.errors import PacketError
from estimator.protocols.recording import BENCH, TELEMETRY, TRUTH, read_recording
from estimator.protocols.telemetry import ALARM_IDS, encode_packet
from estimator.protocols.telemetry.codec import decode_packet

TOPICS = (TELEMETRY, TRUTH, BENCH)


@dataclass(frozen=True)
class Mixed:
    """One packet of the mix: capture time from the start (s), its kind, onboard time and values."""

    at_s: float
    name: str
    t_s: float
    values: dict
    seq: int


def load_mix(path: str | Path) -> list[Mixed]:
    """The recording's packets in capture order (those that do not decode are left out)."""
    rec = read_recording(path, keep=lambda topic, _: topic in TOPICS)
    out, start = [], None
    for m in sorted(rec.messages, key=lambda m: m.log_time_ns):
        try:
            p = decode_packet(m.data)
        except PacketError:
            continue
        start = m.log_time_ns if start is None else start
        out.append(Mixed((m.log_time_ns - start) / 1e9, p.name, p.t_s, dict(p.values), p.seq_count))
    return out


def rates(mix: list[Mixed]) -> dict:
    """Packets per second of each kind and alarm events per second over the recording's span."""
    span = max(m.at_s for m in mix) or 1.0
    kinds: dict[str, int] = {}
    for m in mix:
        kinds[m.name] = kinds.get(m.name, 0) + 1
    busiest = max(sum(1 for m in mix if s <= m.at_s < s + 1.0) for s in range(int(span) + 1))
    return {"span_s": span, "packets": len(mix), "packets_per_s": len(mix) / span,
            "busiest_second_packets": busiest, "alarm_events_per_s": kinds.get("alarm_event", 0) / span,
            "per_kind_per_s": {k: n / span for k, n in sorted(kinds.items())}}


def schedule(mix: list[Mixed], scale: float, duration_s: float) -> list[tuple[float, bytes, int | None]]:
    """(send time from the start s, packet bytes, alarm id or None) for ``duration_s`` at ``scale``."""
    span = max(m.at_s for m in mix) + 1.0
    onboard_span = max(m.t_s for m in mix) - min(m.t_s for m in mix) + 5.0
    out: list[tuple[float, bytes, int | None]] = []
    for n in range(int(duration_s * scale / span) + 1):
        for m in mix:
            at = (m.at_s + n * span) / scale
            if at >= duration_s:
                break
            values, alarm = dict(m.values), None
            if m.name == "alarm_event":
                values["alarm_id"] = alarm = (values["alarm_id"] + 1000 * n) % ALARM_IDS
            t_s = m.t_s + n * onboard_span
            out.append((at, encode_packet(m.name, t_s, values, (m.seq + n * 5000) % 16384), alarm))
    return out


def send(port: int, plan: list[tuple[float, bytes, int | None]], out: Path) -> None:
    """Send each packet at its time (one datagram each, as the onboard sends them); write what was sent."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent_alarms: dict[int, int] = {}
    start = time.monotonic()
    for at, data, alarm in plan:
        while (wait := start + at - time.monotonic()) > 0:
            time.sleep(wait)
        if alarm is not None:
            sent_alarms[alarm] = time.monotonic_ns()
        sock.sendto(data, ("127.0.0.1", port))
    sock.close()
    out.write_text(json.dumps({"sent_total": len(plan), "alarms": sent_alarms}))
