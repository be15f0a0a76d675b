"""Helpers shared by the paper reproductions: arguments, derived seeds, checks and printed tables."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from estimator.errors import ConfigError


def seeds_of(args: argparse.Namespace | None, default: int) -> int:
    """Number of seeds from ``args.seeds`` (None: the default); ConfigError if below 1."""
    value = getattr(args, "seeds", None) if args is not None else None
    n = default if value is None else value
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ConfigError(f"seeds={n!r}: must be an integer >= 1")
    return n


def out_dir_of(args: argparse.Namespace | None, default: str | Path | None = None) -> Path | None:
    """Output folder from ``args.out`` (or the default; None: write no files)."""
    value = getattr(args, "out", None) if args is not None else None
    if value is None:
        return Path(default) if default is not None else None
    return Path(value)


def sub_seed(*parts: int) -> int:
    """A 32-bit seed derived deterministically from integers (seed index, case, ...)."""
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1, np.uint32)[0])


def within_fraction(value: float, reference: float, fraction: float) -> bool:
    """True when value lies within +-fraction of the reference."""
    return bool(abs(value - reference) <= fraction * abs(reference))


def format_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A plain text table, columns right-aligned; floats with 2 decimals."""
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.2f}"
        return str(v)
    cells = [[cell(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(headers)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(headers, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(lines)


def print_block(title: str, text: str, stream: TextIO | None = None) -> None:
    """Print a titled block (to stdout by default)."""
    out = stream or sys.stdout
    print(f"\n{title}\n{text}", file=out)


def print_checks(checks: dict[str, bool], stream: TextIO | None = None) -> None:
    """Print each check of a reproduction as 'ok' or 'NO', then the verdict."""
    lines = [f"{'ok' if v else 'NO'}  {k}" for k, v in checks.items()]
    verdict = "all passed" if checks_passed(checks) else "NOT all passed"
    print_block("checks", "\n".join([*lines, verdict]), stream)


def checks_passed(checks: dict[str, bool]) -> bool:
    """True when every check is true."""
    return bool(checks) and all(bool(v) for v in checks.values())


def stats_cell(v: list) -> str:
    """'mean+-std' of a stats pair, or 'none' when no line was valid."""
    return "none" if v[0] is None else f"{v[0]:.1f}+-{v[1]:.1f}"


def within_10mm(err_mm: np.ndarray) -> float:
    """Share of all lines whose error is within 10 mm (NaN, a flagged line, counts as outside)."""
    return round(float(np.mean(np.abs(np.nan_to_num(err_mm, nan=np.inf)) < 10.0)), 4)


@contextlib.contextmanager
def one_core():
    """Pin this process to one core while timing (restored after); yields the core or None."""
    if not hasattr(os, "sched_setaffinity"):
        yield None
        return
    before = os.sched_getaffinity(0)
    core = min(before)
    os.sched_setaffinity(0, {core})
    try:
        yield core
    finally:
        os.sched_setaffinity(0, before)
