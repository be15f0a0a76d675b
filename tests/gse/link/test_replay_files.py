"""rover-gse --replay on files that hold nothing to show: each is refused (exit 2) naming what is wrong.

Missing, empty, a directory, a file of another type, MCAP of another format version, cut inside its
header or before its first packet, a valid MCAP file of another tool, and a recording of another
telemetry interface version (no packet decodes): never an empty view that looks like a quiet rover.
"""

import json
import struct
import subprocess

import pytest
from mcap.writer import Writer

from tests.gse.recordings import synthetic_drive, write_recording
from tests.processes import script

MAGIC = b"\x89MCAP0\r\n"


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    return write_recording(tmp_path_factory.mktemp("rec") / "whole.mcap", synthetic_drive(duration_s=3.0))


def foreign_mcap(path):
    """A valid MCAP file of another tool: a ROS 2 string topic."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="another tool")
        schema = w.register_schema("std_msgs/String", "ros2msg", b"string")
        channel = w.register_channel("/chatter", "cdr", schema)
        for i in range(20):
            w.add_message(channel, log_time=i, publish_time=i, data=b"hello")
        w.finish()


def newer_interface(whole, path):
    """Every packet 4 bytes longer than this tool's telemetry document says (a field added later)."""
    def longer(data):
        return data[:4] + struct.pack(">H", struct.unpack(">H", data[4:6])[0] + 4) + data[6:] + bytes(4)
    write_recording(path, [(t, topic, longer(data)) for t, topic, data in synthetic_drive(duration_s=3.0)])


CASES = {
    "missing": (lambda w, p: None, "no such file"),
    "directory": (lambda w, p: p.mkdir(), "is a directory"),
    "empty": (lambda w, p: p.write_bytes(b""), "is empty (0 bytes)"),
    "zip": (lambda w, p: p.write_bytes(b"PK\x03\x04" + bytes(300)),
            "is not an MCAP file (it starts with b'PK"),
    "text": (lambda w, p: p.write_text("# notes\n" * 50), "is not an MCAP file (it starts with b'# notes"),
    "cut_in_magic": (lambda w, p: p.write_bytes(MAGIC[:5]), "cut short inside the MCAP header (5 bytes)"),
    "mcap_v1": (lambda w, p: p.write_bytes(w.read_bytes().replace(MAGIC, b"\x89MCAP1\r\n")),
                "MCAP format version '1'; this tool reads version '0'"),
    "cut_before_packets": (lambda w, p: p.write_bytes(w.read_bytes()[:40]),
                           "damaged before its first packet: truncated: the file ends after 40 bytes"),
    "foreign": (lambda w, p: foreign_mcap(p), "holds no packet to show (its messages: /chatter (20))"),
    "newer_interface": (newer_interface, "packets decodes with this tool's telemetry document"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_file_with_nothing_to_show_is_refused_by_name(case, whole, tmp_path):
    make, expected = CASES[case]
    path = tmp_path / f"{case}.mcap"
    make(whole, path)
    summary = tmp_path / "summary.json"
    proc = subprocess.run([script("rover-gse"), "--replay", str(path), "--summary-json", str(summary)],
                          capture_output=True, text=True, timeout=60,
                          env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert f"rover-gse: error: replay file {path}: " in proc.stderr and expected in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and not summary.exists()
    if case == "newer_interface":
        assert "bad_length" in proc.stderr and "another interface version" in proc.stderr


def test_a_cut_recording_says_it_was_cut_short_and_where(tmp_path):
    cut = tmp_path / "cut.mcap"
    data = write_recording(tmp_path / "long.mcap", synthetic_drive()).read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    summary = tmp_path / "s.json"
    proc = subprocess.run([script("rover-gse"), "--replay", str(cut), "--summary-json", str(summary)],
                          capture_output=True, text=True, timeout=60,
                          env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(summary.read_text())["recording"]
    assert rec["damaged"]
    assert rec["damage"].startswith(f"truncated: the file ends after {len(data) // 2} bytes without its")
    assert f"{rec['messages']} messages read before it" in rec["damage"]


@pytest.mark.parametrize("args, expected", [
    (("--stale-after", "0"), "--stale-after 0.0: allowed a number of seconds > 0"),
    (("--stale-after", "nan"), "--stale-after nan: allowed a number of seconds > 0"),
    (("--thresholds", "0.3,0.5,inf"), "--thresholds '0.3,0.5,inf': allowed three increasing slip ratios"),
    (("--thresholds=-1,0.5,0.9",), "--thresholds '-1,0.5,0.9': allowed three increasing slip ratios"),
    (("--summary-json", "{tmp}"), "--summary-json {tmp}: is a directory"),
    (("--summary-json", "/proc/rover-gse-summary.json"), "--summary-json /proc/rover-gse-summary.json: "
                                                          "cannot be written"),
])
def test_bad_options_are_refused_by_name_before_any_work(args, expected, whole, tmp_path):
    args = [a.format(tmp=tmp_path) for a in args]
    shot = tmp_path / "s.png"
    proc = subprocess.run([script("rover-gse"), "--replay", str(whole), "--screenshot", str(shot), *args],
                          capture_output=True, text=True, timeout=60,
                          env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 2 and expected.format(tmp=tmp_path) in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and not shot.exists()
