"""An onboard output folder read back for judging a shard at a time: each phase's lines are read again on
each pass, one shard (SHARD_LINES lines) in memory at once, so that judging a long HIL drive takes memory
that does not grow with its length (estimator.onboard.results.read_output holds every line at once).

The lines are those ``read_output`` gives, in the same order, re-stamped by the same ``t_map``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np

from estimator.mapping.pipeline import LineResult
from estimator.onboard.controller import SWEEPS
from estimator.onboard.results import OnboardOutput, line_results, lines_file, load_summary, shard_paths
from estimator.onboard.slip_stage import TRAVEL_FILE, load_records


class ShardedLines(Sequence[LineResult]):
    """One phase's lines in an onboard output folder: its shards (or its single file), each read on use.

    ``error``: what went wrong when a pass could not read a file (the pass raised it), else None.
    """

    def __init__(self, out_dir: str | Path, phase: str,
                 t_map: Callable[[float], float] | None = None) -> None:
        out = Path(out_dir)
        name = lines_file(phase)
        self.paths = shard_paths(out, name[:-4]) or [out / name]
        self.t_map = t_map
        self.error: Exception | None = None
        self._counts = [self._count(p) for p in self.paths]

    def _count(self, path: Path) -> int:
        try:
            with np.load(path) as data:
                return len(data["t_s"])
        except Exception as exc:
            self.error = exc
            raise

    def __len__(self) -> int:
        return sum(self._counts)

    def __iter__(self) -> Iterator[LineResult]:
        for path in self.paths:
            try:
                with np.load(path) as data:
                    lines = line_results({k: data[k] for k in data.files}, self.t_map)
            except Exception as exc:
                self.error = exc
                raise
            yield from lines

    def __getitem__(self, i: int) -> LineResult:  # type: ignore[override]
        """Line ``i`` (its shard is read): for a look at one line, never for a pass over them all."""
        if not isinstance(i, int):
            raise TypeError("ShardedLines takes one int index")
        i = i + len(self) if i < 0 else i
        for path, n in zip(self.paths, self._counts, strict=True):
            if 0 <= i < n:
                with np.load(path) as data:
                    return line_results({k: data[k] for k in data.files}, self.t_map)[i]
            i -= n
        raise IndexError("ShardedLines index out of range")


def read_output_sharded(out_dir: str | Path, t_map: Callable[[float], float] | None = None) -> OnboardOutput:
    """An onboard output folder as ``read_output`` gives it, its lines read a shard at a time on each pass."""
    out = Path(out_dir)
    records = load_records(out, t_map) if (out / TRAVEL_FILE).exists() else None
    summary = load_summary(out)
    lines = {phase: ShardedLines(out, phase, t_map) for phase in SWEEPS}
    return OnboardOutput(summary, lines, records)  # type: ignore[arg-type]


def read_failed(output: OnboardOutput) -> Exception | None:
    """Why a pass could not read the output's lines (a damaged shard), None when every pass could."""
    for lines in output.lines.values():
        if isinstance(lines, ShardedLines) and lines.error is not None:
            return lines.error
    return None


class AllLines:
    """Every line of an output, the reference sweep's then the moving sweep's (``OnboardOutput.results``)
    without holding them: iterated again on each pass."""

    def __init__(self, output: OnboardOutput) -> None:
        self.output = output

    def __iter__(self) -> Iterator[LineResult]:
        for phase in SWEEPS:
            yield from self.output.lines.get(phase, [])
