"""result.json of ``rover-bench run`` on a disk that may fill: its room is taken before the run starts.

``reserve`` writes a provisional result.json (``provisional: true``, the error saying the run did not
end) padded to ``RESERVED_BYTES`` before the run writes anything big; ``write_final`` writes the real
document over those bytes (no new room needed) and cuts the rest. Should the document not fit and the
disk be full, a small one (no metrics, no provenance: the verdict, the criteria, the error) takes the
reserved room. A run killed outright (SIGKILL) leaves the provisional file, which a suite takes for no
result.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from estimator.errors import DiskFullError, is_disk_full
from estimator.onboard.atomic import reserve_file
from estimator.onboard.atomic import write_over as _write_over
from scenarios.format.schema import Scenario
from scenarios.judging.results import RESULT_FILE, RunResult, dumps
from scenarios.suite.start import RESULT_FD_ENV

RESERVED_BYTES = 64 * 1024
"""Room taken for result.json at the start of a run (a run's whole result is a few kB)."""
PROVISIONAL = "provisional"
"""Key of the reserved document: the run has not written its result (yet)."""
NOT_ENDED = "the run did not end: rover-bench was killed before it wrote its result"


def result_signal() -> int | None:
    """The descriptor a suite gave this run to say that its result is final (RESULT_FD_ENV: the suite then
    starts its next run while this one draws its report), taken out of the environment (the onboard the
    run starts does not inherit it); None outside a suite."""
    text = os.environ.pop(RESULT_FD_ENV, None)
    try:
        return None if text is None else int(text)
    except ValueError:
        return None


def say_result_final(fd: int | None) -> None:
    """Tell the suite the result is final (the descriptor written and closed; a suite gone is ignored)."""
    if fd is None:
        return
    with contextlib.suppress(OSError):
        os.write(fd, b"1")
    with contextlib.suppress(OSError):
        os.close(fd)


def reserve(out_dir: Path, scenario: Scenario) -> Path:
    """Write the provisional result.json padded to RESERVED_BYTES; DiskFullError when there is no room."""
    result = RunResult.judge(scenario.name, scenario.seed, scenario.mode, [], metrics={}, outputs={},
                             duration_wall_s=0.0, error=NOT_ENDED, seeds=scenario.seeds())
    text = dumps({**result.to_dict(), PROVISIONAL: True}).encode("utf-8")
    path = out_dir / RESULT_FILE
    reserve_file(path, text, RESERVED_BYTES)
    return path


def small_document(result: RunResult, why: str) -> dict[str, Any]:
    """The verdict, the criteria and the error only (what survives a full disk)."""
    document = result.to_dict()
    for key in ("metrics", "outputs", "faults"):
        document.pop(key, None)
    document["truncated"] = why
    return document


def write_final(result: RunResult, out_dir: Path, provenance: Mapping[str, Any]) -> Path:
    """result.json with its provenance, over the reserved bytes when it fits; on a full disk the small
    document in their place (DiskFullError only when even that cannot be written)."""
    path = out_dir / RESULT_FILE
    text = (dumps({**result.to_dict(), "provenance": provenance}) + "\n").encode("utf-8")
    try:
        _write_over(path, text)
    except OSError as exc:
        if not is_disk_full(exc):
            raise
        full = DiskFullError.of(exc, path)
        small = dumps(small_document(result, f"metrics and provenance left out: {full}")) + "\n"
        try:
            _write_over(path, small.encode("utf-8"))
        except OSError as again:
            raise DiskFullError.of(again, path) from again
    return path
