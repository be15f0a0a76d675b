"""Run results: result.json (valid JSON always: numpy types converted, NaN -> null) and JUnit XML."""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.format.criteria import CriterionResult

RESULT_FILE = "result.json"
"""Name of the result file inside a run's output folder."""


def to_jsonable(value: Any) -> Any:
    """Plain JSON data from numpy scalars/arrays, tuples, paths, dataclass-like objects; NaN/inf -> None."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, str) or value is None:
        return value
    if isinstance(value, np.ndarray):
        return [to_jsonable(v) for v in value.tolist()]
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [to_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "to_dict"):
        return to_jsonable(value.to_dict())
    return str(value)


def dumps(value: Any) -> str:
    """Strict JSON text (never NaN/Infinity tokens)."""
    return json.dumps(to_jsonable(value), indent=2, allow_nan=False, sort_keys=False)


@dataclass(frozen=True)
class RunResult:
    """The verdict of one scenario run, as written to result.json."""

    scenario: str
    passed: bool
    seed: int
    mode: str
    criteria: tuple[CriterionResult, ...] = ()
    metrics: Mapping[str, Any] = field(default_factory=dict)
    outputs: Mapping[str, Any] = field(default_factory=dict)
    duration_wall_s: float = 0.0
    error: str | None = None
    seeds: Mapping[str, int] = field(default_factory=dict)
    faults: tuple[Mapping[str, Any], ...] = ()
    """The bench's fault log: each scheduled fault as placed, its begin and end, what it did (HIL runs)."""

    @classmethod
    def judge(cls, scenario: str, seed: int, mode: str, criteria: Sequence[CriterionResult], *,
              metrics: Mapping[str, Any], outputs: Mapping[str, Any], duration_wall_s: float,
              error: str | None = None, seeds: Mapping[str, int] | None = None,
              faults: Sequence[Mapping[str, Any]] = ()) -> RunResult:
        """A result that passes exactly when there is no error and every criterion passed."""
        passed = error is None and all(c.passed for c in criteria)
        return cls(scenario=scenario, passed=passed, seed=seed, mode=mode, criteria=tuple(criteria),
                   metrics=dict(metrics), outputs=dict(outputs), duration_wall_s=duration_wall_s,
                   error=error, seeds=dict(seeds or {}), faults=tuple(faults))

    @property
    def failures(self) -> list[CriterionResult]:
        """The criteria that failed."""
        return [c for c in self.criteria if not c.passed]

    def to_dict(self) -> dict[str, Any]:
        """The result.json document (``faults`` only for a run that had some)."""
        return to_jsonable({
            "scenario": self.scenario, "passed": self.passed, "seed": self.seed, "mode": self.mode,
            "criteria": [c.to_dict() for c in self.criteria], "metrics": self.metrics,
            "outputs": self.outputs, "duration_wall_s": self.duration_wall_s, "error": self.error,
            "seeds": self.seeds, **({"faults": list(self.faults)} if self.faults else {}),
        })

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunResult:
        """Read back a result.json document."""
        return cls(scenario=data["scenario"], passed=bool(data["passed"]), seed=int(data["seed"]),
                   mode=data["mode"], criteria=tuple(CriterionResult.from_dict(c) for c in data["criteria"]),
                   metrics=data.get("metrics", {}), outputs=data.get("outputs", {}),
                   duration_wall_s=float(data.get("duration_wall_s") or 0.0), error=data.get("error"),
                   seeds=data.get("seeds", {}), faults=tuple(data.get("faults", ())))

    def write_json(self, out_dir: Path) -> Path:
        """Write ``out_dir/result.json`` (creating the folder) and return its path."""
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / RESULT_FILE
        path.write_text(dumps(self.to_dict()) + "\n", encoding="utf-8")
        return path


def read_result(path: Path) -> RunResult:
    """Load a result.json file (or the one inside a run folder)."""
    path = path / RESULT_FILE if path.is_dir() else path
    return RunResult.from_dict(json.loads(path.read_text(encoding="utf-8")))


_XML_BAD = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def xml_safe(text: str) -> str:
    """Text with the characters XML 1.0 cannot hold replaced by '?'."""
    return _XML_BAD.sub("?", text)


def _testsuite(result: RunResult) -> ET.Element:
    errors = 1 if result.error is not None else 0
    suite = ET.Element("testsuite", {
        "name": result.scenario, "tests": str(len(result.criteria) + errors),
        "failures": str(len(result.failures)), "errors": str(errors), "skipped": "0",
        "time": f"{result.duration_wall_s:.3f}",
    })
    props = ET.SubElement(suite, "properties")
    for name, value in (("seed", result.seed), ("mode", result.mode)):
        ET.SubElement(props, "property", {"name": name, "value": str(value)})
    classname = f"rover-bench.{result.scenario}"
    if result.error is not None:
        case = ET.SubElement(suite, "testcase", {"classname": classname, "name": "run", "time": "0"})
        error = ET.SubElement(case, "error", {"message": xml_safe(result.error), "type": "RunnerError"})
        error.text = xml_safe(result.error)
    for criterion in result.criteria:
        case = ET.SubElement(suite, "testcase", {"classname": classname, "name": xml_safe(criterion.text),
                                                 "time": "0"})
        if not criterion.passed:
            failure = ET.SubElement(case, "failure", {"message": xml_safe(criterion.message),
                                                      "type": "CriterionFailed"})
            failure.text = xml_safe(criterion.message)
    return suite


def junit_xml(results: Sequence[RunResult]) -> str:
    """JUnit XML text: one testsuite per scenario, one testcase per criterion."""
    root = ET.Element("testsuites", {"name": "rover-bench"})
    for result in results:
        root.append(_testsuite(result))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def write_junit(results: RunResult | Sequence[RunResult], path: Path) -> Path:
    """Write JUnit XML for one or several results; returns the path."""
    items = [results] if isinstance(results, RunResult) else list(results)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(junit_xml(items), encoding="utf-8")
    return path
