"""Large .npz files written and read a block of rows at a time, so that a long run's end (its truth, its
moving scan) never holds a whole array that grows with the drive's length.

``write_npz`` writes what ``np.savez`` (or ``np.savez_compressed``) would, each array given whole or as
``Rows``: blocks of rows joined on the first axis, written one after the other into the file's member
(the joined array is never built). ``iter_rows`` reads one array of an .npz back a block of rows at a time;
``np.load`` reads the same files whole.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

BLOCK_BYTES = 4 * 1024 * 1024
"""About how much of an array ``iter_rows`` reads at once."""


@dataclass(frozen=True)
class Rows:
    """An array as blocks of rows, joined on axis 0 (``blocks`` is called again on each pass).

    ``heads``: the shape and dtype of each block without reading it (else a first pass reads them);
    ``empty``: the array written when there is no block.
    """

    blocks: Callable[[], Iterable[np.ndarray]]
    heads: Callable[[], Iterable[tuple[tuple[int, ...], np.dtype]]] | None = None
    empty: np.ndarray = field(default_factory=lambda: np.empty(0))

    def shape_dtype(self) -> tuple[tuple[int, ...], np.dtype] | None:
        """The joined array's shape and dtype (as np.concatenate makes it), None without a block."""
        heads = list(self.heads() if self.heads is not None
                     else ((b.shape, b.dtype) for b in map(np.asarray, self.blocks())))
        if not heads:
            return None
        tails = {shape[1:] for shape, _ in heads}
        if len(tails) != 1 or not heads[0][0]:
            raise ValueError(f"Rows: blocks of shapes {sorted(tails)} do not join on their first axis")
        dtype = np.result_type(*(d for _, d in heads))
        return (sum(shape[0] for shape, _ in heads), *heads[0][0][1:]), dtype

    def joined(self) -> np.ndarray:
        """The whole array in memory (only for small ones, and for object arrays)."""
        blocks = [np.asarray(b) for b in self.blocks()]
        return np.concatenate(blocks) if blocks else self.empty


def write_npz(path: str | Path, arrays: Mapping[str, np.ndarray | Rows], compress: bool = False) -> Path:
    """Write ``arrays`` to one .npz file (deflated members when ``compress``), ``Rows`` block by block;
    returns the path (``.npz`` is not appended)."""
    path = Path(path)
    mode = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(path, "w", compression=mode, allowZip64=True) as archive:
        for key, value in arrays.items():
            with archive.open(f"{key}.npy", "w", force_zip64=True) as member:
                if isinstance(value, Rows):
                    _write_rows(member, value)
                else:
                    np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=True)
    return path


def _write_rows(member: IO[bytes], rows: Rows) -> None:
    """One array's .npy written from its blocks: the header of the joined array, then each block's bytes."""
    found = rows.shape_dtype()
    if found is None or found[1].hasobject:
        np.lib.format.write_array(member, rows.joined(), allow_pickle=True)
        return
    shape, dtype = found
    header = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_2_0(member, header) if _needs_v2(header) else \
        np.lib.format.write_array_header_1_0(member, header)
    for block in rows.blocks():
        member.write(np.ascontiguousarray(block, dtype=dtype).tobytes())


def _needs_v2(header: dict) -> bool:
    """A header too long for format 1.0 (65535 bytes): never for the arrays of a run, checked all the same."""
    return len(repr(header)) > 60000


def npy_head(path: str | Path, key: str) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype of one array of an .npz file, from its header only."""
    with zipfile.ZipFile(path) as archive, archive.open(f"{key}.npy") as member:
        shape, _, dtype = _read_head(member)
    return shape, dtype


def _read_head(member: IO[bytes]) -> tuple[tuple[int, ...], bool, np.dtype]:
    version = np.lib.format.read_magic(member)
    if version == (1, 0):
        return np.lib.format.read_array_header_1_0(member)
    return np.lib.format.read_array_header_2_0(member)


def iter_rows(path: str | Path, key: str, block_bytes: int = BLOCK_BYTES) -> Iterator[np.ndarray]:
    """One array of an .npz file a block of rows at a time (about ``block_bytes`` each), in order; an object
    or Fortran-ordered array, or a 0-d one, comes whole."""
    with zipfile.ZipFile(path) as archive, archive.open(f"{key}.npy") as member:
        shape, fortran, dtype = _read_head(member)
        if dtype.hasobject or fortran or not shape or 0 in shape[1:]:
            with np.load(path, allow_pickle=True) as data:
                yield data[key]
            return
        row_items = int(np.prod(shape[1:], dtype=np.int64))
        row_bytes = max(1, row_items * dtype.itemsize)
        per_block = max(1, block_bytes // row_bytes)
        left = shape[0]
        while left > 0:
            n = min(per_block, left)
            data = member.read(n * row_bytes)
            if len(data) != n * row_bytes:
                raise ValueError(f"{path}: {key} ends before its {shape[0]} rows")
            yield np.frombuffer(data, dtype=dtype).reshape(n, *shape[1:])
            left -= n
