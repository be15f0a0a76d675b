"""A run's result.json with its provenance (the other keys are RunResult's, unchanged)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from scenarios.judging.results import RESULT_FILE, RunResult, dumps


def write_result(result: RunResult, out_dir: Path, provenance: Mapping[str, Any]) -> Path:
    """Write ``out_dir/result.json``: the result's document with a ``provenance`` key; returns its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / RESULT_FILE
    document = {**result.to_dict(), "provenance": provenance}
    path.write_text(dumps(document) + "\n", encoding="utf-8")
    return path
