"""A recording whose file can grow no more (a child process under RLIMIT_FSIZE with SIGXFSZ ignored, so a
write past the limit fails with EFBIG, as one on a full disk fails with ENOSPC): the writer cuts the file
back to its last complete record, ends it with a footer, stops recording and says why; the file reads to
that footer with the project's reader and with mcap's own, never a corrupt compressed chunk."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

from mcap.reader import make_reader

from estimator.protocols.recording import read_recording

LIMIT_BYTES = 300_000

CHILD = textwrap.dedent("""
    import json, random, resource, signal, sys
    from estimator.protocols import recording as rc
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[2]), resource.RLIM_INFINITY))
    rng = random.Random(7)
    writer = rc.RecordingWriter(sys.argv[1], "schema")
    writer.metadata("run", {"scenario": "full_disk"})
    added = 0
    while writer.failure is None:
        writer.add(rc.raw_topic("lrf", "from_device"), rng.randbytes(rng.randrange(50, 600)))
        added += 1
    for _ in range(20):
        writer.add(rc.TELEMETRY, b"late")
    writer.close()
    print(json.dumps({"added": added, "written": sum(writer.counts.values()), "dropped": writer.dropped,
                      "failure": str(writer.failure)}))
""")


def test_a_recording_that_cannot_grow_ends_at_its_last_complete_chunk_with_a_footer(tmp_path):
    path = tmp_path / "recording.mcap"
    done = subprocess.run([sys.executable, "-c", CHILD, str(path), str(LIMIT_BYTES)], capture_output=True,
                          text=True, timeout=120, check=True)
    report = json.loads(done.stdout)
    assert "disk full: cannot write" in report["failure"] and str(path) in report["failure"]
    assert report["dropped"] == 20  # nothing after the failure is written, nothing raises
    assert path.stat().st_size <= LIMIT_BYTES
    recording = read_recording(path)
    assert recording.complete and not recording.damaged, recording.damage
    assert recording.metadata["run"] == {"scenario": "full_disk"}
    n = len(recording.messages)
    assert 0 < n <= report["written"] and report["added"] - n < 200  # at most the chunk in the making lost
    with open(path, "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == n
