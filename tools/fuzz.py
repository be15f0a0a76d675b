"""Fuzz every decoder for N inputs (default 100,000 each) and print one JSON report (``make fuzz``).

Each target (tools/fuzzing/targets.py) gets seeded mutations of its valid inputs and some noise
(tools/fuzzing/mutate.py). Per target: inputs tried, unexpected exceptions (an exception that is not the
decoder's own error; the first traceback, and every distinct one's input in hex, saved to OUT), hangs (an
input taking more than --hang-s of CPU time; one taking --abort-s of wall time is stopped by an alarm),
inputs slower than --hang-s on the wall clock only (waiting for a core), the wall and CPU time, inputs
per second and the peak RSS. Exit 0 when no target found anything, 1 otherwise, 2 for bad arguments.

    python tools/fuzz.py [--inputs N] [--seed S] [--only NAME ...] [--jobs J] [--out out/fuzz]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import os
import random
import resource
import shutil
import signal
import sys
import time
import traceback
from pathlib import Path
from types import FrameType
from typing import Any

from fuzzing.mutate import mutate
from fuzzing.targets import TARGETS, Target, names, workdir

from estimator.errors import ConfigError


class Abort(BaseException):
    """Raised by the alarm when one input runs for --abort-s (a hang that would never end)."""


def _alarm(signum: int, frame: FrameType | None) -> None:
    raise Abort()


def _save(out: Path, name: str, data: bytes, text: str, kind: str) -> str:
    """Write the input (hex) and its traceback; the file's stem."""
    stem = f"{name}-{kind}-{hashlib.sha256(data).hexdigest()[:12]}"
    (out / f"{stem}.hex").write_text(data.hex() + "\n")
    (out / f"{stem}.txt").write_text(text)
    return stem


def fuzz_target(target: Target, inputs: int, seed: int, out: Path, hang_s: float,
                abort_s: float) -> dict[str, Any]:
    """Run one target for ``inputs`` inputs; its report."""
    rng = random.Random(f"{seed}:{target.name}")
    seeds = target.seed_inputs()
    for data in seeds:  # warm up (first imports, caches) untimed; the loop tries the seeds again
        try:
            target.check(data)
        except Exception:
            continue
    errors: dict[str, dict[str, Any]] = {}
    hangs: list[dict[str, Any]] = []
    exceptions = waited = 0
    slowest = 0.0
    start, cpu_start = time.perf_counter(), time.process_time()
    for i in range(inputs):
        data = mutate(rng, seeds, target.tokens, target.max_len)
        t0, cpu0 = time.perf_counter(), time.process_time()
        signal.setitimer(signal.ITIMER_REAL, abort_s)
        try:
            target.check(data)
        except Abort:
            pass
        except Exception as exc:
            exceptions += 1
            where = traceback.extract_tb(exc.__traceback__)[-1]
            key = f"{type(exc).__name__} at {Path(where.filename).name}:{where.lineno}"
            if key not in errors:
                text = "".join(traceback.format_exception(exc))
                errors[key] = {"count": 0, "first_input": i, "input_hex": data.hex()[:2000],
                               "file": _save(out, target.name, data, text, "error"), "traceback": text}
            errors[key]["count"] += 1
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        took, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        slowest = max(slowest, cpu)
        if cpu > hang_s:  # CPU time: on a loaded machine a 4 ms input can wait a second for a core
            text = f"{cpu:.3f} s CPU, {took:.3f} s wall\n"
            hangs.append({"input": i, "cpu_s": round(cpu, 3), "wall_s": round(took, 3),
                          "file": _save(out, target.name, data, text, "hang")})
        elif took > hang_s:
            waited += 1
    wall = time.perf_counter() - start
    return {"target": target.name, "doc": target.doc, "inputs": inputs, "seeds": len(seeds),
            "unexpected_exceptions": exceptions, "distinct_exceptions": list(errors.values()),
            "hangs": len(hangs), "hang_inputs": hangs[:20], "slowest_input_cpu_s": round(slowest, 4),
            "slow_wall_not_cpu": waited, "cpu_s": round(time.process_time() - cpu_start, 1),
            "wall_s": round(wall, 2), "inputs_per_s": round(inputs / wall) if wall else None,
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}


def _fuzz_named(job: tuple[str, int, int, Path, float, float]) -> dict[str, Any]:
    """``fuzz_target`` by target name, in a worker process of --jobs (its own alarm handler)."""
    name, *rest = job
    signal.signal(signal.SIGALRM, _alarm)
    report = fuzz_target(TARGETS[name], *rest)  # type: ignore[arg-type]
    (rest[2] / f"{name}.json").write_text(json.dumps(report, indent=2) + "\n")  # kept if the run stops
    if multiprocessing.parent_process() is not None:  # a worker ends without atexit: remove its files now
        shutil.rmtree(workdir(), ignore_errors=True)
    print(f"{name}: {report['inputs']} inputs, {report['unexpected_exceptions']} unexpected exceptions, "
          f"{report['hangs']} hangs, {report['wall_s']} s ({report['inputs_per_s']}/s)", file=sys.stderr)
    return report


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, fuzz each target in turn, print and save the JSON report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=int, default=100_000, help="inputs per decoder (default 100000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the mutations (default 0)")
    parser.add_argument("--only", nargs="+", default=[], metavar="NAME",
                        help=f"targets to run (default all): {', '.join(TARGETS)}")
    parser.add_argument("--out", type=Path, default=Path("out/fuzz"), help="findings and report folder")
    parser.add_argument("--hang-s", type=float, default=1.0, help="an input slower than this is a hang")
    parser.add_argument("--abort-s", type=float, default=30.0, help="an input is stopped after this long")
    parser.add_argument("--jobs", type=int, default=1, help="targets fuzzed at once, one process each")
    args = parser.parse_args(argv)
    try:
        chosen = names(args.only)
    except ConfigError as exc:
        parser.error(str(exc))
    if args.inputs < 1 or args.jobs < 1:
        parser.error("--inputs and --jobs: allowed >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    stdout = os.dup(1)
    os.dup2(2, 1)  # what the decoders' imports print (pybullet's banner) goes to stderr, the JSON to stdout
    started = time.perf_counter()
    jobs = [(name, args.inputs, args.seed, args.out, args.hang_s, args.abort_s) for name in chosen]
    if args.jobs == 1:
        reports = [_fuzz_named(job) for job in jobs]
    else:  # the slow targets (the files: fewest examples in CI) start first; the report keeps the order
        slow_first = sorted(jobs, key=lambda job: TARGETS[job[0]].ci_examples)
        with multiprocessing.get_context("fork").Pool(args.jobs, maxtasksperchild=1) as pool:
            done = {r["target"]: r for r in pool.map(_fuzz_named, slow_first, chunksize=1)}
        reports = [done[name] for name in chosen]
    summary = {"command": " ".join(["tools/fuzz.py", *(argv if argv is not None else sys.argv[1:])]),
               "seed": args.seed, "inputs_per_target": args.inputs, "targets": reports,
               "total_inputs": sum(r["inputs"] for r in reports),
               "total_unexpected_exceptions": sum(r["unexpected_exceptions"] for r in reports),
               "total_hangs": sum(r["hangs"] for r in reports),
               "wall_s": round(time.perf_counter() - started, 1)}
    text = json.dumps(summary, indent=2)
    (args.out / "report.json").write_text(text + "\n")
    sys.stdout.flush()
    os.dup2(stdout, 1)
    print(text)
    return 1 if summary["total_unexpected_exceptions"] or summary["total_hangs"] else 0


if __name__ == "__main__":
    sys.exit(main())
