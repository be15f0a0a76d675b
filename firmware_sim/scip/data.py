"""Scan data of the SCIP emulator: step range and clusters cut from a scan line, and the encoded reply."""

from __future__ import annotations

import numpy as np

from estimator.protocols.samples import LRF_DMIN_MM, LRF_STEPS, ScanLine
from estimator.protocols.scip import GdCommand, MdCommand

DEFAULT_INTENSITY = 1000
"""Intensity reported for a step with an echo when the backend gives none (assumed: ScanLine has none)."""


def full_line(scan: ScanLine, n_steps: int = LRF_STEPS) -> np.ndarray:
    """Ranges of every step 0..n_steps-1 (a reduced line is spread back onto its steps; gaps read 0)."""
    out = np.zeros(n_steps, dtype=np.int64)
    idx = scan.step_indices()
    ok = (idx >= 0) & (idx < n_steps)
    for offset in range(scan.cluster):
        sel = idx[ok] + offset
        keep = sel < n_steps
        out[sel[keep]] = np.asarray(scan.ranges_mm, dtype=np.int64)[ok][keep]
    return out


def clustered(values: np.ndarray, start: int, end: int, cluster: int) -> np.ndarray:
    """Values of steps start..end grouped by ``cluster`` (0 = 1); a cluster reports its SMALLEST value."""
    c = max(int(cluster), 1)
    part = np.asarray(values[start : end + 1], dtype=np.int64)
    n = -(-len(part) // c)
    padded = np.full(n * c, np.iinfo(np.int64).max, dtype=np.int64)
    padded[: len(part)] = part
    smallest: np.ndarray = padded.reshape(n, c).min(axis=1)
    return smallest


def intensities_for(ranges_mm: np.ndarray, scan: ScanLine) -> np.ndarray:
    """Intensities of the steps: the backend's if the scan line carries them, else a constant for echoes."""
    given = getattr(scan, "intensities", None)
    if given is not None:
        return np.asarray(given, dtype=np.int64)
    return np.where(ranges_mm >= LRF_DMIN_MM, DEFAULT_INTENSITY, 0).astype(np.int64)


def scan_values(scan: ScanLine, command: GdCommand | MdCommand) -> tuple[np.ndarray, np.ndarray | None]:
    """Range values (and intensities for ME/GE) of one scan as the command asks, clipped to its encoding."""
    ranges = full_line(scan)
    limit = (1 << (6 * command.CHARS)) - 1
    values = np.minimum(clustered(ranges, command.start, command.end, command.cluster), limit)
    if not command.INTENSITY:
        return values, None
    inten = clustered(intensities_for(ranges, scan), command.start, command.end, command.cluster)
    return values, np.minimum(inten, limit)
