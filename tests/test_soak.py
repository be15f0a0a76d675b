"""The soak (tools/soak.py): a 3-minute HIL drive at real time, the bench's and the onboard's resident
set, descriptors and threads sampled every 10 s and flat within 5 % after the first minute; the bench's
peak after the drive (the run's end) within twice its median while driving.

``make soak`` runs the one-hour version (samples every minute, flat after the first 5 minutes).
"""

from __future__ import annotations

import importlib.util
import io
import json
from pathlib import Path

import pytest

from estimator.onboard.results import reserve_summary, write_summary

SPEC = importlib.util.spec_from_file_location("soak", Path(__file__).parents[1] / "tools" / "soak.py")
soak = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(soak)

DRIVE_S = 150.0
"""The moving part: with the onboard's start-up and its reference sweep, three minutes of drive."""
INTERVAL_S = 10.0
WARMUP_S = 60.0
SOAK_TIMEOUT_S = 900
"""The soak's three minutes, the onboard's start, its results written and the run judged, under load."""


def _sample(t_s, bench_rss, onboard_rss=1000, fds=10, threads=3, driving=True):
    return {"t_s": t_s, "driving": driving, "bench": {"rss_kib": bench_rss, "fds": fds, "threads": threads},
            "onboard": {"rss_kib": onboard_rss, "fds": fds, "threads": threads}}


def test_flatness_judges_after_the_warmup_and_while_driving_only():
    samples = [_sample(0, 500), *[_sample(t, 1000 + t) for t in range(10, 50, 10)],
               _sample(50, 1100), _sample(60, 5000, driving=False)]
    verdict = soak.flatness(samples, warmup_s=10, tolerance=0.05)
    assert verdict["flat"] and verdict["samples_judged"] == 4  # the last drive sample is not judged
    assert verdict["figures"]["bench.rss_kib"] == {"first": 1010, "last": 1040, "min": 1010, "max": 1040,
                                                   "early_median": 1010, "late_median": 1040,
                                                   "growth": 0.0297, "flat": True}
    spike = [_sample(t, 1000, fds=10 + (t == 30)) for t in range(10, 100, 10)]
    spike[3]["onboard"]["rss_kib"] = 1200  # one sample while a shard is written: no leak
    spike[5]["onboard"]["rss_kib"] = 900
    assert soak.flatness(spike, warmup_s=10, tolerance=0.05)["flat"]
    grown = [_sample(t, 1000 + 10 * t) for t in range(10, 100, 10)]  # a lasting growth
    verdict = soak.flatness(grown, warmup_s=10, tolerance=0.05)
    assert not verdict["flat"] and not verdict["figures"]["bench.rss_kib"]["flat"]
    assert verdict["figures"]["onboard.rss_kib"]["flat"]
    assert not soak.flatness(samples[:2], warmup_s=10, tolerance=0.05)["flat"], "too few samples"


def test_a_process_over_the_rss_limit_stops_the_soak():
    assert soak.over_limit(_sample(0, 5 * 1024 * 1024), 4096) == "bench RSS 5120.0 MiB over 4096 MiB"
    assert soak.over_limit(_sample(0, 1024), 4096) == ""


def test_the_onboard_drives_while_its_folder_holds_its_start_files_and_shards(tmp_path):
    for name in ("onboard.log", "endpoints.json", "lines_moving.00003.npz",
                 ".reconstruction_reference.00000.npz.0123abcd.tmp"):
        (tmp_path / name).write_bytes(b"")
    assert soak.driving(tmp_path)
    reserve_summary(tmp_path)  # the room the onboard takes for its summary when it starts
    assert soak.driving(tmp_path)
    write_summary(tmp_path, {"stopped_by": "plan"})
    assert not soak.driving(tmp_path)


def test_the_end_phase_is_the_bench_after_the_drive_within_twice_its_drive_median(tmp_path):
    sampler = soak.Sampler(1, tmp_path, 10.0, lambda record: None)
    sampler.samples = [_sample(t, 1000 + t) for t in range(10, 60, 10)]
    reserve_summary(tmp_path)
    sampler.note_end(55.0, {"rss_kib": 1900})  # still driving: not the end
    write_summary(tmp_path, {"stopped_by": "plan"})
    for t, rss in ((60.5, 1200), (61.0, 1950), (61.5, 1300)):
        sampler.note_end(t, {"rss_kib": rss})
    sampler.note_end(62.0, None)  # the bench has gone
    end = sampler.end_phase(2.0, run_peak_kib=1950)
    assert end == {"bench_peak_rss_kib": 1950, "drive_median_rss_kib": 1030, "bound_kib": 2060.0,
                   "end_factor": 2.0, "reads": 3, "run_peak_rss_kib": 1950, "within": True}
    assert sampler.end_started_s == 60.5
    sampler.note_end(62.5, {"rss_kib": 4000})  # a run's end that grows with the drive's length
    assert not sampler.end_phase(2.0)["within"]
    assert soak.Sampler(1, tmp_path, 10.0, lambda record: None).end_phase()["within"], "no end seen"


@pytest.fixture(scope="module")
def soaked(tmp_path_factory):
    """The 3-minute soak: its JSON lines and its verdict."""
    out = io.StringIO()
    verdict = soak.soak(tmp_path_factory.mktemp("soak"), DRIVE_S, INTERVAL_S, WARMUP_S, 0.05, stream=out)
    lines = [json.loads(line) for line in out.getvalue().splitlines()]
    return lines, verdict


def _figures(verdict, proc):
    return {name: verdict["figures"][f"{proc}.{name}"] for name in soak.FIGURES}


@pytest.mark.slow
@pytest.mark.paced
@pytest.mark.timeout(SOAK_TIMEOUT_S)
def test_the_soak_samples_as_json_lines_and_the_run_passes(soaked):
    lines, verdict = soaked
    assert lines[-1] == verdict and verdict["verdict"] is True
    assert verdict["run_exit"] == 0 and not verdict["aborted"], verdict
    samples = lines[:-1]
    assert len(samples) >= DRIVE_S / INTERVAL_S
    assert all(set(s) == {"t_s", "driving", "bench", "onboard"} for s in samples)
    assert verdict["samples_judged"] >= (DRIVE_S - WARMUP_S) / INTERVAL_S - 2, verdict


@pytest.mark.slow
@pytest.mark.paced
@pytest.mark.timeout(SOAK_TIMEOUT_S)
def test_the_run_s_end_stays_within_twice_the_drive_s_memory(soaked):
    _, verdict = soaked
    end = verdict["end_phase"]
    assert end["within"] and end["reads"] > 0, end


@pytest.mark.slow
@pytest.mark.paced
@pytest.mark.timeout(SOAK_TIMEOUT_S)
def test_the_bench_stays_flat(soaked):
    _, verdict = soaked
    figures = _figures(verdict, "bench")
    assert all(f["flat"] for f in figures.values()), figures


@pytest.mark.slow
@pytest.mark.paced
@pytest.mark.timeout(SOAK_TIMEOUT_S)
def test_the_onboard_keeps_its_descriptors_and_threads(soaked):
    _, verdict = soaked
    figures = _figures(verdict, "onboard")
    assert figures["fds"]["flat"] and figures["threads"]["flat"], figures


@pytest.mark.slow
@pytest.mark.paced
@pytest.mark.timeout(SOAK_TIMEOUT_S)
def test_the_onboard_memory_stays_flat(soaked):
    _, verdict = soaked
    assert verdict["figures"]["onboard.rss_kib"]["flat"], verdict["figures"]["onboard.rss_kib"]
