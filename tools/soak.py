"""Soak: a long HIL drive at real time, the bench's and the onboard's resources sampled as it runs.

Runs ``rover-bench run`` on a generated scenario (flat ground, a slow drive, the tilt nodding for the
whole drive, the onboard's downlink recorded) as a child process, and every ``--interval-s`` reads,
for the bench process and for its ``rover-onboard`` child, the resident set (VmRSS), the open file
descriptors (/proc/PID/fd) and the threads (/proc/PID/status). Prints one JSON line per sample and a
final JSON verdict: each figure is flat when, after ``--warmup-s``, the median of the last third of the
samples exceeds that of the first third by at most ``--tolerance`` (a lasting growth; a single sample
taken while a shard is written is no leak). The run's end is judged too: from the first look (every
``GUARD_S``) that finds the onboard no longer driving until the bench exits (reading the truth and the
onboard's results, judging, writing truth.npz, the reconstruction, result.json and report.html), the bench's
resident set is read every ``GUARD_S``; its peak (``end_phase`` in the verdict) must stay within
``--end-factor`` (2) times the bench's median resident set while driving, whatever the drive's length.
Exit 0 when flat, the end within its bound and the run passed, 1 otherwise.

``make soak`` runs the one-hour drive (samples every minute, flat after the first 5 minutes); the
test tests/test_soak.py runs a 3-minute one (samples every 10 s, flat after the first minute).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import resource
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

from estimator.onboard.results import SUMMARY_FILE, load_summary

FIGURES = ("rss_kib", "fds", "threads")
"""What is sampled of each process."""
PROCESSES = ("bench", "onboard")
ONBOARD_MARKS = ("rover-onboard", "estimator.onboard.cli")
"""How the onboard's command line reads (its console script, or the module the bench starts)."""
SPEED_M_S = 0.001
"""Drive speed: 3.6 m in an hour, so that the rover stays on its flat terrain (8 m x 10 m)."""
RUN_CODE = "import sys; from scenarios.cli.main import main; sys.exit(main())"
START_FILES = frozenset({"command.key", "endpoints.json", "onboard.log", "onboard.toml",
                         "replay_window.json"})
"""What the onboard's output folder holds while it drives (replay_window.json once a command is accepted),
beside the room it reserves for its summary; anything else: it is writing its results."""
SHARD_NAME = re.compile(r"(lines|reconstruction)_[a-z]+\.\d{5}\.npz($|\.[0-9a-f]+\.tmp$)")
"""A shard of results the onboard spills while it drives (or its temporary file)."""
JSONL_FILE = "soak.jsonl"
MAX_RSS_MIB = 4096
"""A process over this resident set stops the soak (a leak must not take the machine with it)."""
GUARD_S = 0.5
"""How often the RSS limit is checked between samples (and the end phase's resident set read)."""
END_FACTOR = 2.0
"""The bench's peak resident set after the drive may reach this many times its median while driving."""

SCENARIO_TOML = """\
# Soak drive (tools/soak.py): flat ground, a slow drive, the tilt nodding for the whole drive.
[scenario]
name = "soak"
description = "Soak: {duration_s:g} s HIL drive at real time, resources sampled"
duration_s = {duration_s!r}
seed = 7
mode = "hil"

[terrain]
kind = "flat"

[rover]
build = "four_wheel"
speed_m_s = {speed_m_s!r}

[tilt]
reference = "sweep"
plan = "nod"
start_deg = 60.0
end_deg = 30.0
rate_deg_s = 7.0

[attitude_error]
mode = "none"

[lrf]
noise_mm = 5.0

[disturbance]
kind = "none"

[[criteria]]
metric = "lines_lost"
op = "=="
value = 0
text = "no scan line is lost between the LRF and the estimator over the soak"
"""


def write_scenario(path: Path, duration_s: float, speed_m_s: float = SPEED_M_S) -> Path:
    """The soak scenario file (its moving part lasts duration_s)."""
    path.write_text(SCENARIO_TOML.format(duration_s=float(duration_s), speed_m_s=speed_m_s), encoding="utf-8")
    return path


def status_fields(pid: int) -> dict[str, int]:
    """VmRSS (KiB) and Threads of a process from /proc/PID/status."""
    out: dict[str, int] = {}
    with open(f"/proc/{pid}/status", encoding="ascii", errors="replace") as f:
        for line in f:
            key, _, value = line.partition(":")
            if key == "VmRSS":
                out["rss_kib"] = int(value.split()[0])
            elif key == "Threads":
                out["threads"] = int(value.split()[0])
    return out


def sample_process(pid: int) -> dict[str, int] | None:
    """rss_kib, fds and threads of a live process, or None once it has gone."""
    try:
        figures = status_fields(pid)
        figures["fds"] = len(os.listdir(f"/proc/{pid}/fd"))
    except (OSError, ValueError):
        return None
    return figures if set(FIGURES) <= set(figures) else None


def children(pid: int) -> list[int]:
    """Pids of a process's children (every thread's)."""
    out: list[int] = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for task in tasks:
        try:
            with open(f"/proc/{pid}/task/{task}/children", encoding="ascii") as f:
                out += [int(p) for p in f.read().split()]
        except OSError:
            continue
    return out


def find_onboard(pid: int) -> int | None:
    """The pid of the rover-onboard process below ``pid`` (searched depth first), or None."""
    for child in children(pid):
        try:
            with open(f"/proc/{child}/cmdline", "rb") as f:
                cmdline = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if any(mark in cmdline for mark in ONBOARD_MARKS):
            return child
        below = find_onboard(child)
        if below is not None:
            return below
    return None


def driving(onboard_dir: Path) -> bool:
    """The onboard is still driving: its output folder holds only what it writes at start-up and the shards
    of results it spills as it drives (estimator/onboard/results.py), finished or being written."""
    try:
        names = set(os.listdir(onboard_dir)) - START_FILES
    except OSError:
        return True
    if SUMMARY_FILE in names:
        try:
            load_summary(onboard_dir)
        except FileNotFoundError:  # only the reserved room: the summary is not written yet
            names.discard(SUMMARY_FILE)
        except (OSError, ValueError):
            pass  # being written over its room: the run is ending
    return all(SHARD_NAME.match(name.lstrip(".")) for name in names)


def flatness(samples: Sequence[dict[str, Any]], warmup_s: float, tolerance: float) -> dict[str, Any]:
    """Per process and figure after the warm-up: first, last, min, max, and the growth (the median of the
    last third of the samples against the median of the first third, relative); ``flat`` when no
    figure grows by more than ``tolerance`` (and at least two samples are judged, with both processes
    alive and driving). A leak is a lasting growth: one sample taken while a shard is written (a file
    open, a buffer held) moves a single value and neither median. The last sample of the drive is not
    judged: the onboard may be assembling its results by then."""
    drive = [s for s in samples if s.get("driving", True) and all(s.get(p) for p in PROCESSES)]
    kept = [s for s in drive[:-1] if s["t_s"] >= warmup_s]
    figures: dict[str, Any] = {}
    flat = len(kept) >= 2
    for proc in PROCESSES:
        for name in FIGURES:
            values = [s[proc][name] for s in kept]
            if not values:
                continue
            third = max(1, len(values) // 3)
            early, late = statistics.median(values[:third]), statistics.median(values[-third:])
            growth = (late - early) / early if early else float("inf")
            ok = growth <= tolerance
            flat = flat and ok
            figures[f"{proc}.{name}"] = {"first": values[0], "last": values[-1], "min": min(values),
                                         "max": max(values), "early_median": early, "late_median": late,
                                         "growth": round(growth, 4), "flat": ok}
    return {"flat": flat, "samples_judged": len(kept), "figures": figures}


def take_sample(t_s: float, bench_pid: int, onboard_pid: int | None, onboard_dir: Path) -> dict[str, Any]:
    """One sample: the time, whether the onboard still drives, each process's figures (None: gone)."""
    return {"t_s": round(t_s, 1), "driving": driving(onboard_dir), "bench": sample_process(bench_pid),
            "onboard": sample_process(onboard_pid) if onboard_pid is not None else None}


def over_limit(sample: dict[str, Any], max_rss_mib: float) -> str:
    """'onboard RSS 4100.2 MiB over 4096 MiB' when a process has grown past the limit, else ''."""
    for proc in PROCESSES:
        figures = sample.get(proc)
        if figures and figures["rss_kib"] > max_rss_mib * 1024:
            return f"{proc} RSS {figures['rss_kib'] / 1024:.1f} MiB over {max_rss_mib:g} MiB"
    return ""


class Sampler:
    """Samples a bench process and its onboard every interval_s while the bench runs."""

    def __init__(self, bench_pid: int, onboard_dir: Path, interval_s: float, emit: Callable[[dict], None],
                 max_rss_mib: float = MAX_RSS_MIB) -> None:
        self.bench_pid, self.onboard_dir = bench_pid, onboard_dir
        self.interval_s, self.emit, self.max_rss_mib = interval_s, emit, max_rss_mib
        self.onboard_pid: int | None = None
        self.samples: list[dict[str, Any]] = []
        self.aborted = ""
        """Why the soak stopped the run before its end ('' when it ran to its end)."""
        self.end_rss_kib: list[int] = []
        """The bench's resident set read every GUARD_S once the onboard stopped driving (its end phase)."""
        self.end_started_s: float | None = None
        """When the soak first found the onboard no longer driving (s from the start)."""

    def run(self, running: Callable[[], bool], clock: Callable[[], float] = time.monotonic,
            sleep: Callable[[float], None] = time.sleep) -> list[dict[str, Any]]:
        """Sample until the bench ends or a process passes the RSS limit (then ``aborted`` says so)."""
        t0 = clock()
        next_s = self.interval_s
        while running():
            now = clock() - t0
            if now < next_s:
                self.aborted = self.guard(now)
                if self.aborted:
                    break
                sleep(min(GUARD_S, next_s - now))
                continue
            next_s += self.interval_s
            if self.onboard_pid is None or sample_process(self.onboard_pid) is None:
                self.onboard_pid = find_onboard(self.bench_pid)
            sample = take_sample(now, self.bench_pid, self.onboard_pid, self.onboard_dir)
            self.samples.append(sample)
            self.note_end(now, sample["bench"])
            self.emit(sample)
            self.aborted = over_limit(sample, self.max_rss_mib)
            if self.aborted:
                break
        return self.samples

    def guard(self, now_s: float = 0.0) -> str:
        """Between samples: why to stop now (a process past the RSS limit), else ''; once the onboard has
        stopped driving, the bench's resident set is kept (its end phase)."""
        figures = {proc: sample_process(pid) if pid is not None else None
                   for proc, pid in (("bench", self.bench_pid), ("onboard", self.onboard_pid))}
        self.note_end(now_s, figures["bench"])
        return over_limit(figures, self.max_rss_mib)

    def note_end(self, now_s: float, bench: dict[str, int] | None) -> None:
        """The bench's resident set in its end phase (after a sample found the onboard no longer driving)."""
        if bench is None:
            return
        if self.end_started_s is None and not driving(self.onboard_dir):
            self.end_started_s = now_s
        if self.end_started_s is not None:
            self.end_rss_kib.append(bench["rss_kib"])

    def end_phase(self, end_factor: float = END_FACTOR, run_peak_kib: int | None = None) -> dict[str, Any]:
        """The end phase's figures (KiB): the bench's peak RSS after the drive, its median while driving,
        the bound (``end_factor`` times it) and whether the peak stayed within it (True when no end was seen:
        the bench ended before the next look); ``run_peak_kib``: the bench's peak over the whole run (its
        rusage), reported beside."""
        drive = [s["bench"]["rss_kib"] for s in self.samples if s.get("driving", True) and s.get("bench")]
        median = statistics.median(drive) if drive else None
        peak = max(self.end_rss_kib) if self.end_rss_kib else None
        bound = end_factor * median if median else None
        return {"bench_peak_rss_kib": peak, "drive_median_rss_kib": median, "bound_kib": bound,
                "end_factor": end_factor, "reads": len(self.end_rss_kib), "run_peak_rss_kib": run_peak_kib,
                "within": peak is None or bound is None or peak <= bound}


def stop_run(proc: subprocess.Popen, onboard_pid: int | None, grace_s: float = 30.0) -> None:
    """End an aborted soak: the onboard first (the bench then ends its run), the bench if it lingers."""
    if onboard_pid is not None:
        with contextlib.suppress(OSError):  # it has just ended by itself
            os.kill(onboard_pid, signal.SIGTERM)
    try:
        proc.wait(grace_s)
    except subprocess.TimeoutExpired:
        proc.terminate()
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()


def soak(out_dir: Path, duration_s: float, interval_s: float, warmup_s: float, tolerance: float,
         stream: TextIO = sys.stdout, max_rss_mib: float = MAX_RSS_MIB,
         end_factor: float = END_FACTOR) -> dict[str, Any]:
    """Run the soak drive, print the samples and the verdict as JSON lines (to ``stream`` and to
    OUT/soak.jsonl); returns the verdict."""
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario = write_scenario(out_dir / "soak.toml", duration_s)
    run_dir = out_dir / "run"
    cmd = [sys.executable, "-c", RUN_CODE, "run", str(scenario), "--out", str(run_dir)]
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    t0 = time.monotonic()
    with open(out_dir / JSONL_FILE, "w", encoding="utf-8") as jsonl, \
            open(out_dir / "run.log", "w", encoding="utf-8") as log:
        def emit(record: dict) -> None:
            line = json.dumps(record)
            for out in (stream, jsonl):
                print(line, file=out, flush=True)

        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        sampler = Sampler(proc.pid, run_dir / "onboard", interval_s, emit, max_rss_mib)
        try:
            sampler.run(lambda: proc.poll() is None)
        finally:  # aborted, or interrupted: the onboard is the bench's child, stopped first
            if proc.poll() is None:
                stop_run(proc, sampler.onboard_pid or find_onboard(proc.pid))
            code = proc.wait()
        verdict = flatness(sampler.samples, warmup_s, tolerance)
        end = sampler.end_phase(end_factor, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
        verdict.update(verdict=True, run_exit=code, aborted=sampler.aborted, end_phase=end,
                       wall_s=round(time.monotonic() - t0, 1), duration_s=duration_s, interval_s=interval_s,
                       warmup_s=warmup_s, tolerance=tolerance,
                       ok=verdict["flat"] and end["within"] and code == 0 and not sampler.aborted)
        if code != 0:
            log_text = (out_dir / "run.log").read_text(encoding="utf-8", errors="replace")
            verdict["run_log_tail"] = log_text[-1500:]
        emit(verdict)
    return verdict


def build_parser() -> argparse.ArgumentParser:
    """The soak's command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/soak"), help="output folder")
    parser.add_argument("--duration-s", type=float, default=3600.0, help="the drive's moving part")
    parser.add_argument("--interval-s", type=float, default=60.0, help="time between samples")
    parser.add_argument("--warmup-s", type=float, default=300.0, help="samples before this are not judged")
    parser.add_argument("--tolerance", type=float, default=0.05, help="allowed relative change")
    parser.add_argument("--max-rss-mib", type=float, default=MAX_RSS_MIB,
                        help="stop the run when a process's resident set passes this")
    parser.add_argument("--end-factor", type=float, default=END_FACTOR,
                        help="the bench's peak RSS after the drive may be this times its drive median")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: 0 when every figure stayed flat and the run passed, 1 otherwise."""
    args = build_parser().parse_args(argv)
    verdict = soak(args.out, args.duration_s, args.interval_s, args.warmup_s, args.tolerance,
                   max_rss_mib=args.max_rss_mib, end_factor=args.end_factor)
    return 0 if verdict["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
