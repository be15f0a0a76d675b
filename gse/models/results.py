"""Scenario results (plain Python): read result.json or JUnit XML, and compare two runs side by side.

The GSE imports nothing of the scenario layer: it reads the files that ``rover-bench run`` writes,
as any other tool would (keys of result.json as docs/scenarios.md lists them; JUnit as the bench writes it,
one testcase per criterion, the measured value inside the failure message).
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError


@dataclass(frozen=True)
class Criterion:
    """One criterion: its text, measured value (None when not measured), threshold and pass/fail."""

    text: str
    passed: bool
    value: float | None = None
    threshold: Any = None
    metric: str = ""
    message: str = ""


@dataclass(frozen=True)
class ScenarioResult:
    """One run's verdict and criteria, and where it came from."""

    scenario: str
    passed: bool
    criteria: tuple[Criterion, ...]
    seed: int | None = None
    mode: str = ""
    error: str | None = None
    source: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        """PASS, FAIL or ERROR."""
        return "ERROR" if self.error else ("PASS" if self.passed else "FAIL")


def load_result(path: Path) -> ScenarioResult:
    """A result.json, a JUnit XML file, or a run folder holding result.json; bad files raise ConfigError."""
    path = Path(path)
    if path.is_dir():
        path = path / "result.json"
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"result file {path}: cannot be read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"result file {path}: not UTF-8 text ({exc.reason} at byte {exc.start}); allowed "
                          "a result.json or JUnit XML of rover-bench run") from exc
    if text.lstrip().startswith("<"):
        return _from_junit(text, path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"result file {path}: not JSON nor JUnit XML ({exc})") from exc
    return _from_json(data, path)


def _typed(value: Any, types: tuple[type, ...], where: str, allowed: str, path: Path) -> Any:
    """value if it is of one of the types (true and false are no numbers here), else ConfigError naming it."""
    if isinstance(value, types) and (bool in types or not isinstance(value, bool)):
        return value
    raise ConfigError(f"result file {path}: {where} = {value!r}: allowed {allowed}")


def _from_json(data: Any, path: Path) -> ScenarioResult:
    if not isinstance(data, dict) or "scenario" not in data or "criteria" not in data:
        raise ConfigError(f"result file {path}: a result.json needs the keys 'scenario' and 'criteria'")
    criteria = []
    for i, c in enumerate(_typed(data["criteria"], (list,), "criteria", "a list of criteria", path)):
        if not isinstance(c, dict) or "text" not in c or "passed" not in c:
            raise ConfigError(f"result file {path}: criterion {i} needs 'text' and 'passed', got {c!r}")
        passed = _typed(c["passed"], (bool,), f"criterion {i} 'passed'", "true or false", path)
        value = _typed(c.get("value"), (int, float, type(None)), f"criterion {i} 'value'", "a number or null",
                       path)
        criteria.append(Criterion(str(c["text"]), passed, _number(value), c.get("threshold"),
                                  str(c.get("metric", "")), str(c.get("note", ""))))
    passed = _typed(data.get("passed", all(c.passed for c in criteria)), (bool,), "'passed'", "true or false",
                    path)
    seed = _typed(data.get("seed"), (int, type(None)), "'seed'", "an integer or null", path)
    return ScenarioResult(str(data["scenario"]), passed, tuple(criteria), seed, str(data.get("mode", "")),
                          data.get("error"), str(path), dict(data.get("metrics") or {}))


_MEASURED = re.compile(r"measured (?P<metric>\S+) = (?P<value>[-+0-9.eEinfa]+); required (?P<req>[^)]*)\)")


def _from_junit(text: str, path: Path) -> ScenarioResult:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ConfigError(f"result file {path}: malformed JUnit XML ({exc})") from exc
    suite = root if root.tag == "testsuite" else root.find("testsuite")
    if suite is None:
        raise ConfigError(f"result file {path}: JUnit XML without a <testsuite>")
    props = {p.get("name"): p.get("value") for p in suite.iter("property")}
    criteria, error = [], None
    for case in suite.iter("testcase"):
        err = case.find("error")
        if err is not None:
            error = err.get("message") or (err.text or "error")
            continue
        failure = case.find("failure")
        message = failure.get("message", "") if failure is not None else ""
        match = _MEASURED.search(message)
        criteria.append(Criterion(case.get("name", ""), failure is None,
                                  _number(match["value"]) if match else None,
                                  match["req"] if match else None, match["metric"] if match else "", message))
    passed = error is None and all(c.passed for c in criteria)
    seed = props.get("seed")
    return ScenarioResult(suite.get("name", ""), passed, tuple(criteria),
                          int(seed) if seed not in (None, "") else None, props.get("mode") or "", error,
                          str(path))


def _number(value: Any) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


@dataclass(frozen=True)
class ComparedRow:
    """One criterion in two runs (None where a run lacks it)."""

    text: str
    a: Criterion | None
    b: Criterion | None

    @property
    def delta(self) -> float | None:
        """b's value minus a's, when both were measured."""
        if self.a is None or self.b is None or self.a.value is None or self.b.value is None:
            return None
        return self.b.value - self.a.value

    @property
    def changed(self) -> bool:
        """True when the pass/fail differs (or one run lacks the criterion)."""
        return self.a is None or self.b is None or self.a.passed != self.b.passed


def compare(a: ScenarioResult, b: ScenarioResult) -> list[ComparedRow]:
    """The criteria of both runs aligned by text: a's order first, then those only b has."""
    by_b = {c.text: c for c in b.criteria}
    rows = [ComparedRow(c.text, c, by_b.pop(c.text, None)) for c in a.criteria]
    rows += [ComparedRow(text, None, c) for text, c in by_b.items()]
    return rows
