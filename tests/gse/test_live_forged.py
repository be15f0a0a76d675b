"""rover-gse live, as an operator starts it, fed from plain UDP sockets the way the red team did: forged,
replayed, out-of-bounds and oversized packets are refused and counted by reason (its --summary-json, written
when SIGTERM closes it), none is shown, and the tool redraws throughout and raises STALE on time.

With a key (--key-file): an untagged STUCK alarm (no_tag), one tagged with another key (bad_tag), a valid
packet sent again 60 s of device time later (replayed), an attitude at t = 9e12 s (out_of_bounds) and a
tagged packet from 127.0.0.3 (refused_source). Without a key: a tile packet with spread-out indices (the
grid stayed bounded) and a 60,000-byte datagram."""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import struct
import subprocess
import time
from pathlib import Path

import pytest

from estimator.protocols import telemetry as tm
from estimator.protocols.telemetry.definitions import PRIMARY_HEADER_BYTES
from estimator.protocols.telemetry.examples import DEFAULTS, pkt
from tests.estimator.protocols.test_telemetry_auth import patched
from tests.processes import child, script

ENV = {"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"}


def key_file(path: Path) -> tuple[Path, bytes]:
    key = os.urandom(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as f:
        f.write(key.hex() + "\n")
    return path, key


def start(tmp_path: Path, *extra: str):
    summary = tmp_path / "summary.json"
    cmd = [script("rover-gse"), "--listen", "127.0.0.1:0", "--rover", "127.0.0.1:9", "--stale-after", "3",
           "--summary-json", str(summary), *extra]
    return child(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV), summary


def address_of(proc) -> tuple[str, int]:
    ready, _, _ = select.select([proc.stdout], [], [], 60)
    line = proc.stdout.readline() if ready else "(nothing printed in 60 s)"
    assert line.startswith("rover-gse: telemetry on 127.0.0.1:"), line + proc.stderr.read()
    host, _, port = line.split()[3].rstrip(",").rpartition(":")
    return host, int(port)


def send(address, datagrams, source: str = "127.0.0.1") -> None:
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        tx.bind((source, 0))
        for d in datagrams:
            tx.sendto(d, address)
            time.sleep(0.01)
    finally:
        tx.close()


def close_and_read(proc, summary: Path) -> dict:
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 0, proc.stderr.read()
    return json.loads(summary.read_text())


def settle(seconds: float) -> None:
    time.sleep(seconds)        # the tool redraws meanwhile (5 Hz): counted in the summary


@pytest.mark.slow
def test_forged_replayed_and_out_of_bounds_telemetry_is_refused_with_a_key(tmp_path):
    path, key = key_file(tmp_path / "command.key")
    stuck = dict(DEFAULTS["alarm_event"], level=3, previous_level=0, value=0.95, threshold=0.9)
    proc_cm, summary = start(tmp_path, "--key-file", str(path))
    with proc_cm as proc:
        address = address_of(proc)
        good = [tm.encode_packet("attitude", 100.0 + 0.05 * i, DEFAULTS["attitude"], i, key=key)
                for i in range(10)]
        send(address, good)
        far = tm.encode_packet("attitude", 100.5, DEFAULTS["attitude"], 10, key=key)
        far = far[:PRIMARY_HEADER_BYTES] + struct.pack(">q", int(9e12 * 1e6)) + far[PRIMARY_HEADER_BYTES + 8:]
        far = far[:-32] + tm.telemetry_tag(key, far[:-32])  # even with the right key: out of bounds
        send(address, [
            tm.encode_packet("alarm_event", 100.6, stuck),                                  # no tag
            tm.encode_packet("alarm_event", 100.6, stuck, key=os.urandom(32)),             # another key
            far,
        ])
        send(address, [tm.encode_packet("estimator_state", 160.0, dict(DEFAULTS["estimator_state"]), 0,
                                        key=key)])                                        # the time moves on
        send(address, [good[3]])                                                          # 60 s old: replay
        send(address, [tm.encode_packet("alarm_event", 160.1, stuck, key=key)], source="127.0.0.3")
        settle(4.5)                                                                       # silent: STALE
        s = close_and_read(proc, summary)
    packets = s["packets"]
    assert packets["received"] == {"attitude": 10, "estimator_state": 1}, packets
    assert packets["rejected_reasons"] == {"no_tag": 1, "bad_tag": 1, "out_of_bounds": 1, "replayed": 1}
    assert packets["refused_source"] == 1 and s["recording"]["refused_source_last"].startswith("127.0.0.3:")
    assert s["alarms"] == [] or all(a["level"] < 3 for a in s["alarms"])
    assert s["stuck_risk"]["name"] == "none" and s["alarms_shown"] == []
    assert s["onboard_time_s"] == [160.0, 160.0]
    assert s["stale"] is True and s["recording"]["authenticated"] is True
    assert s["recording"]["redraws"] >= 5 and packets["display_errors"] == {}


@pytest.mark.slow
def test_a_spread_tile_packet_and_an_oversized_datagram_are_refused_and_the_tool_keeps_drawing(tmp_path):
    proc_cm, summary = start(tmp_path)
    with proc_cm as proc:
        address = address_of(proc)
        tiles = pkt("reconstruction_tile", 1.0)
        spread = patched(patched(tiles, "reconstruction_tile", "tile_ix", "h", -32768),
                         "reconstruction_tile", "tile_iy", "h", 32767)
        send(address, [pkt("attitude", 1.0), spread, bytes(60_000),
                       pkt("reconstruction_tile", 1.0, tile_ix=-32),
                       pkt("reconstruction_tile", 1.0, tile_ix=31, tile_iy=31)])
        settle(4.5)
        s = close_and_read(proc, summary)
    packets = s["packets"]
    assert packets["received"] == {"attitude": 1, "reconstruction_tile": 2}, packets
    assert packets["rejected_reasons"]["out_of_bounds"] == 1 and packets["rejected_total"] == 2
    assert s["recording"]["authenticated"] is False and s["stale"] is True
    assert s["recording"]["redraws"] >= 8 and packets["display_errors"] == {}
