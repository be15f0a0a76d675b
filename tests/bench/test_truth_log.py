"""The truth log keeps memory flat: spilled to disk in chunks (read back whole, or from a time on) or
bounded to its newest records."""

from __future__ import annotations

import numpy as np

from bench.truth import TruthLog


def _fill(log: TruthLog, n: int) -> None:
    for i in range(n):
        log.record("lrf", 0.05 * i, ranges=np.full(761, i), tilt=float(i))


def test_spilled_log_reads_back_every_record_in_order(tmp_path):
    log = TruthLog()
    log.spill_to(tmp_path, chunk_records=7)
    _fill(log, 50)
    assert len(list(tmp_path.glob("lrf.*.npz"))) == 7
    ch = log.channel("lrf")
    assert ch["t"].shape == (50,) and ch["ranges"].shape == (50, 761)
    assert np.array_equal(ch["tilt"], np.arange(50.0)) and np.array_equal(ch["ranges"][:, 0], np.arange(50))
    recent = log.channel("lrf", since_s=2.0)
    assert recent["t"][0] <= 2.0 <= recent["t"][-1] and len(recent["t"]) < 20
    saved = np.load(log.save_npz(tmp_path / "truth.npz"))
    assert np.array_equal(saved["lrf/tilt"], np.arange(50.0))


def test_bounded_log_keeps_the_newest_records():
    log = TruthLog()
    _fill(log, 5)
    log.bound(10)
    _fill(log, 30)
    ch = log.channel("lrf")
    assert len(ch["t"]) == 10 and ch["tilt"][-1] == 29.0 and ch["tilt"][0] == 20.0
