"""rover-gse live archives its session, run as an operator runs it, fed from a plain UDP socket playing the
rover: the session folder ($XDG_STATE_HOME/rover-gse/sessions by default, or --archive DIR) holds an MCAP of
every datagram received and the event log, which ``rover-gse --replay`` plays back with the same alarms and
events; --no-archive writes none; a full disk (a file size limit, as a full disk refuses a write) stops the
archive with a message naming it, never the tool."""

from __future__ import annotations

import json
import random
import resource
import select
import signal
import socket
import subprocess
import time
from datetime import datetime
from pathlib import Path

from estimator.protocols.recording import TELEMETRY, read_recording
from estimator.protocols.telemetry.examples import pkt
from gse.link.archive import EVENTS_TOPIC
from tests.processes import child, script

ENV = {"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"}


def start(tmp_path: Path, *extra: str, preexec_fn=None):
    summary = tmp_path / "summary.json"
    cmd = [script("rover-gse"), "--listen", "127.0.0.1:0", "--rover", "127.0.0.1:9", "--stale-after", "1",
           "--summary-json", str(summary), *extra]
    env = {**ENV, "XDG_STATE_HOME": str(tmp_path / "state")}
    return child(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                 preexec_fn=preexec_fn), summary


def lines_of(proc, n: int) -> list[str]:
    """The first n lines printed: the first waited for (60 s at most), the rest printed right after it (read
    from the pipe's buffer, where the first read may have put them: select would not see them)."""
    ready, _, _ = select.select([proc.stdout], [], [], 60)
    out = [proc.stdout.readline() if ready else "(nothing printed in 60 s)"]
    assert out[0].startswith("rover-gse: telemetry on 127.0.0.1:"), out
    return out + [proc.stdout.readline() for _ in range(n - 1)]


def address_of(line: str) -> tuple[str, int]:
    host, _, port = line.split()[3].rstrip(",").rpartition(":")
    return host, int(port)


def send(address, datagrams) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for d in datagrams:
            tx.sendto(d, address)
            time.sleep(0.002)


def close_and_read(proc, summary: Path) -> dict:
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    return json.loads(summary.read_text())


def session(seq0: int = 0) -> list[bytes]:
    return [pkt("status", 1.0, seq=seq0), pkt("alarm_event", 1.1, seq=seq0, alarm_id=0, level=1, value=0.31,
                                              threshold=0.3),
            pkt("alarm_event", 1.5, seq=seq0 + 1, alarm_id=1, level=2, previous_level=1, value=0.52,
                threshold=0.5), pkt("status", 2.0, seq=seq0 + 1)]


def utc_s(text: str) -> float:
    """An ISO 8601 UTC ('...Z') as epoch seconds."""
    return datetime.fromisoformat(text.replace("Z", "+00:00")).timestamp()


def test_a_live_session_is_archived_and_replays_with_its_alarms_and_events(tmp_path):
    proc_cm, summary = start(tmp_path)
    datagrams = session()
    with proc_cm as proc:
        first, second = lines_of(proc, 2)
        default = tmp_path / "state" / "rover-gse" / "sessions"
        assert second.startswith(f"rover-gse: session archive in {default}")
        folder = Path(second.split(" in ", 1)[1].strip())
        send(address_of(first), datagrams)
        time.sleep(2.5)                                              # quiet past --stale-after: STALE
        live = close_and_read(proc, summary)
    rec = read_recording(folder / "session.mcap")
    assert rec.complete and [m.data for m in rec.topic(TELEMETRY)] == datagrams
    events = [json.loads(m.data) for m in rec.topic(EVENTS_TOPIC)]
    texts = [e["text"] for e in events]
    assert texts[0] == f"session archive in {folder}"
    assert "alarm CAUTION raised value 0.310 threshold 0.300" in texts
    assert "link STALE: no telemetry in time" in texts
    assert all(e["utc"].endswith("Z") for e in events) and events == live["events"]
    assert live["archive"]["problem"] == "" and live["archive"]["messages"][TELEMETRY] == len(datagrams)
    for name in ("alarms.csv", "commands.csv", "events.csv", "events.jsonl"):
        assert (folder / name).stat().st_size > 0, name
    replayed = tmp_path / "replayed.json"
    done = subprocess.run([script("rover-gse"), "--replay", str(folder / "session.mcap"), "--summary-json",
                           str(replayed)], capture_output=True, text=True, timeout=120, env=ENV)
    assert done.returncode == 0, done.stderr
    again = json.loads(replayed.read_text())
    assert again["events"] == live["events"]
    # each alarm as it was; its UTC the capture time of its packet, which the live tool saw a moment later
    assert [{**a, "utc": ""} for a in again["alarms"]] == [{**a, "utc": ""} for a in live["alarms"]]
    assert all(abs(utc_s(a["utc"]) - utc_s(b["utc"])) < 1.0 for a, b in zip(again["alarms"], live["alarms"],
                                                                          strict=True))
    assert [a["name"] for a in again["alarms_shown"]] == ["warning", "caution"]


def test_no_archive_writes_none_and_the_two_options_together_are_refused(tmp_path):
    proc_cm, summary = start(tmp_path, "--no-archive")
    with proc_cm as proc:
        assert lines_of(proc, 2)[1] == "rover-gse: session archive off (--no-archive)\n"
        close_and_read(proc, summary)
    assert not (tmp_path / "state" / "rover-gse" / "sessions").exists()
    both = subprocess.run([script("rover-gse"), "--archive", str(tmp_path), "--no-archive"],
                          capture_output=True, text=True, timeout=60, env=ENV)
    assert both.returncode == 2 and "--archive and --no-archive: give one of them" in both.stderr


LIMIT_BYTES = 256 * 1024


def _small_files() -> None:
    """In the child: a file may not grow past LIMIT_BYTES (a write past it fails with EFBIG, as a full disk's
    fails with ENOSPC); SIGXFSZ ignored, so the write fails instead of killing the process."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT_BYTES, resource.RLIM_INFINITY))


def test_a_full_disk_stops_the_archive_with_a_message_never_the_tool(tmp_path):
    rng = random.Random(21)
    noise = [rng.randbytes(900) for _ in range(600)]                # 540 kB that no compression shrinks
    proc_cm, summary = start(tmp_path, "--archive", str(tmp_path / "archive"), preexec_fn=_small_files)
    with proc_cm as proc:
        first, second = lines_of(proc, 2)
        folder = Path(second.split(" in ", 1)[1].strip())
        address = address_of(first)
        send(address, noise)
        time.sleep(1.0)
        send(address, session())                                     # after the archive stopped: still shown
        time.sleep(1.0)
        s = close_and_read(proc, summary)
        err = proc.stderr.read()
    assert "rover-gse: ARCHIVE STOPPED (session.mcap): disk full: cannot write" in err, err
    assert s["archive"]["problem"].startswith("ARCHIVE STOPPED (session.mcap): disk full")
    assert str(folder) in s["archive"]["problem"] and "the tool goes on without it" in s["archive"]["problem"]
    assert [a["name"] for a in s["alarms_shown"]] == ["warning", "caution"]       # the tool went on
    assert s["packets"]["rejected_total"] >= 590
    assert any(e["kind"] == "archive" and "ARCHIVE STOPPED" in e["text"] for e in s["events"])
    assert (folder / "session.mcap").stat().st_size <= LIMIT_BYTES
    rec = read_recording(folder / "session.mcap")                  # it reads back to where it stopped
    assert not rec.damaged and 0 < len(rec.topic(TELEMETRY)) < len(noise)
    assert [m.data for m in rec.topic(TELEMETRY)] == noise[:len(rec.topic(TELEMETRY))]
